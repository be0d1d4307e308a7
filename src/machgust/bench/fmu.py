"""FMU speed for ``machgust bench`` (issue 9): the scenario's FMU stepped by a C host and through fmpy.

:func:`bench_fmu` exports the scenario's FMI 2.0 FMU, compiles ``fmu/bench_host.c`` (a host with no
Python that ``dlopen``\\ s the binary) and times the co-simulation loop — set ``w_gust_mps``, ``doStep(dt)``,
read every output — per communication step, and the same number of internal steps in one ``doStep``;
then the same FMU through fmpy (``simulate_fmu`` with the gust as input, and an ``FMU2Slave`` loop).
Measured numbers only: medians of repeats, never a pass/fail gate.
"""

from __future__ import annotations

import contextlib
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from machgust.bench.core import median_seconds
from machgust.integrations.fmu.export import FmuBuildError, fmi_include_dir, fmu_source_dir

#: The issue's goal for the C host [steps/s].
GOAL_C_HOST_STEPS_PER_S = 1_000_000


def compile_bench_host(out: Path) -> Path:
    """Return ``out`` after compiling ``fmu/bench_host.c`` into that executable with gcc."""
    gcc = shutil.which("gcc")
    if gcc is None:
        raise FmuBuildError("bench: gcc not found on PATH")
    cmd = [gcc, "-O2", "-std=c99", "-Wall", f"-I{fmi_include_dir()}", str(fmu_source_dir() / "bench_host.c"),
           "-o", str(out), "-ldl", "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise FmuBuildError(f"gcc failed ({proc.returncode}): {proc.stderr.strip()[:2000]}")
    return out


def _gust(n: int) -> np.ndarray:
    k = np.arange(n)
    return np.sin(0.05 * k) + 0.3 * np.cos(0.31 * k)  # the bench host's gust


def run_c_host(host: Path, fmu_path: Path, n_steps: int, repeats: int, workdir: Path) -> dict[str, Any]:
    """Return the C host's timings of the FMI 2.0 FMU at ``fmu_path``: per repeat of ``n_steps`` steps,
    wall and CPU seconds of the per-step loop and of one ``doStep`` over the same internal steps."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu_path))
    if not md.fmiVersion.startswith("2"):
        raise ValueError(f"{fmu_path}: the C host drives FMI 2.0 FMUs, not {md.fmiVersion}")
    unzip = workdir / "unzipped"
    with zipfile.ZipFile(fmu_path) as zf:
        zf.extractall(unzip)
    lib = unzip / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = sorted(v.valueReference for v in md.modelVariables if v.causality == "output")
    if outputs != list(range(outputs[0], outputs[0] + len(outputs))):
        raise ValueError(f"{fmu_path}: output value references are not contiguous")
    dt = float(md.defaultExperiment.stepSize)
    cmd = [str(host), str(lib), md.guid, str(vr["w_gust_mps"]), str(outputs[0]), str(len(outputs)), repr(dt),
           str(n_steps), str(repeats)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=600)
    if proc.returncode != 0:
        raise RuntimeError(f"bench host failed ({proc.returncode}): {proc.stderr.strip()[:2000]}")
    rows: dict[str, list[tuple[float, float]]] = {"step": [], "substep": []}
    checksum = None
    for line in proc.stdout.splitlines():
        f = line.split()
        if f[0] in rows:
            rows[f[0]].append((float(f[2]), float(f[3])))
        elif f[0] == "checksum":
            checksum = float(f[1])
    if len(rows["step"]) != repeats or len(rows["substep"]) != repeats or checksum is None:
        raise RuntimeError(f"bench host: unexpected output {proc.stdout[:500]!r}")
    out: dict[str, Any] = {"n_steps": n_steps, "repeats": repeats, "outputs": len(outputs), "dt_s": dt,
                           "finite": bool(np.isfinite(checksum))}
    for key, r in rows.items():
        wall = statistics.median(w for w, _ in r)
        cpu = statistics.median(c for _, c in r)
        out[f"{key}_wall_s"] = [w for w, _ in r]
        out[f"{key}_cpu_s"] = [c for _, c in r]
        out[f"{key}s_per_s"] = n_steps / wall
        out[f"{key}s_per_s_cpu"] = n_steps / cpu
    return out


def run_fmpy(fmu_path: Path, n_steps: int, repeats: int) -> dict[str, Any]:
    """Return fmpy's steps/s on the FMU at ``fmu_path`` (medians of ``repeats``): ``simulate_fmu``
    with the gust as an input signal, and an ``FMU2Slave`` / ``FMU3Slave`` loop (set w, doStep, get outputs)."""
    import fmpy
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmu_path))
    dt = float(md.defaultExperiment.stepSize)
    w = _gust(n_steps + 1)
    # Every real input gets a signal (the gust, any command inputs held at 0): fmpy prints a warning on
    # stdout for each missing one, where `bench --json` puts its one JSON object.
    inputs = [v.name for v in md.modelVariables if v.causality == "input" and v.type in ("Real", "Float64")]
    signals = np.zeros(n_steps + 1, dtype=[("time", float), *((n, float) for n in inputs)])
    signals["time"] = np.arange(n_steps + 1) * dt
    signals["w_gust_mps"] = w
    unzip = extract(str(fmu_path))
    try:
        def simulate() -> None:
            with contextlib.redirect_stdout(sys.stderr):  # fmpy's own messages are not the command's output
                fmpy.simulate_fmu(unzip, model_description=md, stop_time=n_steps * dt, output_interval=dt,
                                  input=signals, validate=False)

        v3 = md.fmiVersion.startswith("3")
        vr = {v.name: v.valueReference for v in md.modelVariables}
        outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]

        def slave_loop() -> None:
            cls = FMU3Slave if v3 else FMU2Slave
            s = cls(guid=md.instantiationToken if v3 else md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
            s.instantiate()
            if v3:
                s.enterInitializationMode(startTime=0.0)
            else:
                s.setupExperiment(startTime=0.0)
                s.enterInitializationMode()
            s.exitInitializationMode()
            set_w, get_y = (s.setFloat64, s.getFloat64) if v3 else (s.setReal, s.getReal)
            vw = [vr["w_gust_mps"]]
            for n in range(n_steps):
                set_w(vw, [float(w[n])])
                s.doStep(n * dt, dt)
                get_y(outputs)
            s.terminate()
            s.freeInstance()

        t_sim = median_seconds(simulate, repeats)
        t_loop = median_seconds(slave_loop, repeats)
    finally:
        shutil.rmtree(unzip, ignore_errors=True)
    return {"n_steps": n_steps, "repeats": repeats, "simulate_fmu_s": t_sim,
            "simulate_fmu_steps_per_s": n_steps / t_sim, "slave_loop_s": t_loop,
            "slave_loop_steps_per_s": n_steps / t_loop}




def bench_fmu(scenario, dt_s: float = 0.005, *, n_steps: int = 1_000_000, repeats: int = 5,
              fmpy_steps: int = 20_000, fmpy_repeats: int = 3, time_model=None, quick: bool = False) -> dict[str, Any]:
    """Return the FMU speed figures of ``scenario`` (the SST: ``scenarios/sst_m27.toml``) at ``dt_s`` [s].

    Exports the FMI 2.0 FMU, runs the C host for ``n_steps`` steps × ``repeats`` (after a warm-up
    repeat) and fmpy for ``fmpy_steps`` × ``fmpy_repeats``. ``quick`` divides the step counts by 10.
    ``time_model``: ``build_time_model(scenario, dt_s=dt_s)`` if the caller already has it.

    Keys: ``states``, ``export_s``; ``c_host`` (``steps_per_s`` — median wall time of the per-step
    loop set w / doStep(dt) / get all outputs —, ``steps_per_s_cpu``, ``substeps_per_s`` for one
    doStep over the same internal steps, per-repeat seconds); ``fmpy`` (``simulate_fmu_steps_per_s``,
    ``slave_loop_steps_per_s``); ``goal_c_host_steps_per_s``.
    """
    from machgust.integrations.fmu.export import scenario_fmu

    if quick:
        n_steps, fmpy_steps = max(1, n_steps // 10), max(1, fmpy_steps // 10)
    with tempfile.TemporaryDirectory(prefix="machgust-fmu-bench-") as tmp:
        work = Path(tmp)
        t0 = time.perf_counter()
        r = scenario_fmu(scenario, work / "bench.fmu", fmi_version=2, dt_s=dt_s, time_model=time_model)
        t_export = time.perf_counter() - t0
        host = compile_bench_host(work / "bench_host")
        c = run_c_host(host, r.path, n_steps, repeats, work)
        f = run_fmpy(r.path, fmpy_steps, fmpy_repeats)
    return {
        "states": r.n_states, "dt_s": r.dt_s, "export_s": t_export,
        "c_host": {"steps_per_s": c["steps_per_s"], "steps_per_s_cpu": c["steps_per_s_cpu"],
                   "substeps_per_s": c["substeps_per_s"], "substeps_per_s_cpu": c["substeps_per_s_cpu"],
                   "n_steps": n_steps, "repeats": repeats, "step_wall_s": c["step_wall_s"],
                   "substep_wall_s": c["substep_wall_s"], "finite": c["finite"]},
        "fmpy": f,
        "goal_c_host_steps_per_s": GOAL_C_HOST_STEPS_PER_S,
    }


def human_bench_fmu(r: dict[str, Any]) -> str:
    """Return the ``machgust bench`` line of :func:`bench_fmu`'s result."""
    c, f = r["c_host"], r["fmpy"]
    return (f"FMU ({r['states']} states, dt {r['dt_s']:g} s): C host {c['steps_per_s']:,.0f} steps/s "
            f"({c['steps_per_s_cpu']:,.0f} per CPU second; set w, doStep, get outputs; goal ≥ "
            f"{r['goal_c_host_steps_per_s']:,}), one doStep of {c['n_steps']:,} internal steps "
            f"{c['substeps_per_s']:,.0f} steps/s ({c['substeps_per_s_cpu']:,.0f} per CPU second); fmpy "
            f"simulate_fmu {f['simulate_fmu_steps_per_s']:,.0f} steps/s, fmpy slave loop "
            f"{f['slave_loop_steps_per_s']:,.0f} steps/s")
