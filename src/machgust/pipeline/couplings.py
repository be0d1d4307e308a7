"""The stages beyond one scenario's analysis: run logs, FMU export, JSBSim, grid convergence and campaigns."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from machgust.campaigns.converge import ConvergenceStudy
from machgust.errors import InputError, MachgustError
from machgust.gla.controller import Controller
from machgust.integrations.fmu.export import ExportResult
from machgust.integrations.jsbsim.cosim import CosimResult
from machgust.scenario.loader import Scenario
from machgust.timedomain.model import TimeModel


@dataclass(frozen=True)
class Replay:
    """A run log replayed: ``identical`` when the rerun reproduced every logged output bit for bit;
    ``summary`` the ``replay`` command's JSON-able result (keys in docs/cli.md)."""

    identical: bool
    summary: dict[str, Any]


def replay(path: str | PathLike[str]) -> Replay:
    """Return the replay of an MCAP run log (``simulate --log`` or ``cosim --log``).

    The model is rebuilt from the scenario text and step stored in the log, re-run on the logged inputs
    (JSBSim too, for a co-simulation log) and compared with the logged outputs bit for bit.

    Examples
    --------
    >>> import tempfile, pathlib, machgust as mg
    >>> sc = mg.load_scenario("scenarios/seed_wing_tail_m25.toml")
    >>> log = pathlib.Path(tempfile.mkdtemp()) / "run.mcap"
    >>> _ = mg.simulate(sc, duration_s=20.0, seed=3, log_path=log)
    >>> mg.replay(log).identical
    True
    """
    from machgust.records.runlog import read_run_log
    from machgust.records.runlog import replay as replay_run

    try:
        kind = read_run_log(path, allow_corrupt=True).kind
    except MachgustError:
        kind = None  # replay_run reports what is wrong with the file
    if kind == "cosim":
        from machgust.integrations.jsbsim.log import replay_cosim

        r = replay_cosim(path)
    else:
        r = replay_run(path)
    return Replay(bool(r.get("identical")), r)


def export_fmu(scenario: Scenario, path: str | PathLike[str], *, fmi_version: int = 2, dt_s: float | None = None,
               model: TimeModel | None = None,
               controller: str | PathLike[str] | Controller | None = None) -> ExportResult:
    """Write the scenario's discrete gust block as an FMI 2.0 or 3.0 co-simulation FMU (a new file).

    The FMU carries the time model at ``dt_s`` [s] (default 0.005, or the controller's step) and its
    turbulence filter (input: the gust, or the seeded built-in turbulence); it needs gcc to compile its C
    sources. ``model``: the scenario's time model at ``dt_s`` if already built. ``controller``: a law from
    ``machgust gla`` (its file or :class:`~machgust.gla.controller.Controller`) closed around the model in
    the FMU, sampled at its step; the command inputs stay (added to the law's) and the law's commands are
    the outputs ``law_delta_<name>_cmd_rad``.

    Examples
    --------
    >>> import tempfile, pathlib, machgust as mg
    >>> sc = mg.load_scenario("scenarios/seed_wing_tail_m25.toml")
    >>> fmu = mg.export_fmu(sc, pathlib.Path(tempfile.mkdtemp()) / "seed.fmu", fmi_version=3)
    >>> fmu.fmi_version, fmu.path.suffix
    (3, '.fmu')
    """
    from machgust.gla.controller import as_controller
    from machgust.integrations.fmu.export import scenario_fmu

    if not str(path).endswith(".fmu"):
        raise InputError(f"-o: {path} must end in .fmu")
    ctl = None if controller is None else as_controller(controller)[0]
    if ctl is not None and dt_s is not None and abs(dt_s - ctl.dt_s) > 1e-12 * ctl.dt_s:
        raise InputError(f"--dt-s: {dt_s:g} s; an FMU with --controller steps at the controller's {ctl.dt_s:g} s")
    step = dt_s if dt_s is not None else (ctl.dt_s if ctl is not None else 0.005)
    return scenario_fmu(scenario, Path(path), fmi_version=fmi_version, dt_s=step, time_model=model, controller=ctl)


@dataclass(frozen=True)
class JsbsimAircraft:
    """A JSBSim aircraft written from a scenario; ``summary`` the ``jsbsim-aircraft`` command's result."""

    aircraft_dir: Path
    engine_dir: Path
    summary: dict[str, Any]


def jsbsim_aircraft(scenario: Scenario, out_dir: str | PathLike[str]) -> JsbsimAircraft:
    """Write a JSBSim aircraft (airframe, mass, rigid aerodynamics from the Mach box, engine) into
    ``out_dir`` (new or empty) and return where it went.

    Examples
    --------
    >>> import tempfile, pathlib, machgust as mg
    >>> sc = mg.load_scenario("scenarios/sst_m27.toml")
    >>> ac = mg.jsbsim_aircraft(sc, pathlib.Path(tempfile.mkdtemp()) / "jsbsim")
    >>> ac.summary["name"], ac.aircraft_dir.is_dir()
    ('machgust_sst_m27', True)
    """
    from machgust.integrations.jsbsim.aircraft import trim_alpha_estimate_deg, write_aircraft

    out = Path(out_dir)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(f"-o: {out} exists and is not an empty folder; choose a new one (nothing is overwritten)")
    g = write_aircraft(scenario, out)
    summary = {"name": g.name, "aircraft_dir": str(g.aircraft_dir), "engine_dir": str(g.engine_dir),
               "mass_kg": g.mass_kg, "x_cg_m": g.x_cg_m, "iyy_kgm2": g.iyy_kgm2, "rated_thrust_n": g.rated_thrust_n,
               "alpha_trim_estimate_deg": trim_alpha_estimate_deg(scenario, g.aero, g.mass_kg),
               "aero": asdict(g.aero)}
    return JsbsimAircraft(Path(g.aircraft_dir), Path(g.engine_dir), summary)


@dataclass(frozen=True)
class Cosimulation:
    """A JSBSim co-simulation run: ``result`` the time histories; ``summary`` the ``cosim`` command's result."""

    result: CosimResult
    summary: dict[str, Any]


def cosim(scenario: Scenario, *, aircraft: str = "generated", duration_s: float = 60.0, dt_s: float | None = None,
          seed: int = 0, discrete_gust_h_ft: float | None = None, elastic: bool = True,
          log_path: str | PathLike[str] | None = None, controller: str | PathLike[str] | Controller | None = None,
          pilot_csv: str | PathLike[str] | None = None, gust: bool = True) -> Cosimulation:
    """Return a run of JSBSim's rigid-body dynamics with the aeroelastic block in the loop.

    ``aircraft``: ``"generated"`` (written from the scenario) or a bundled JSBSim aircraft; ``dt_s``: the
    step [s] (default 1/120 s, or the controller's); ``discrete_gust_h_ft``: a 1−cos gust of that gradient
    [ft] instead of turbulence; ``gust`` False: calm air; ``elastic`` False turns the block's elastic and
    unsteady increments off. ``log_path``: write the run log (a new file).

    ``controller``: a law from ``machgust gla`` (its file or :class:`~machgust.gla.controller.Controller`) in
    the block's loop, sampled at its step. ``pilot_csv``: a pilot input, columns ``t_s`` and
    ``elevator_cmd_norm`` (JSBSim's normalised pitch command added to the trim's, interpolated linearly
    onto the steps, its last value held), which moves JSBSim's elevator and, with it, the block's control
    named ``elevator``.

    ``summary`` (the ``cosim --json`` object): ``aircraft``, ``trim`` {``alpha_deg``, ``throttle``,
    ``elevator_deg``}, ``steps``, ``dt_s``, ``wall_s``, ``realtime_factor``, ``drift`` {``altitude_ft``,
    ``mach``}, ``outputs`` (per block output its ``unit``, ``rms``, ``peak``), ``exchange``, ``log``,
    ``elevator_control`` (the block's control that follows JSBSim's elevator, or None),
    ``elevator_peak_deg`` (JSBSim's elevator from trim), ``controller`` (None, or {``file``, ``order``,
    ``sensors``, ``commands``}).

    Examples
    --------
    >>> import machgust as mg
    >>> run = mg.cosim(mg.load_scenario("scenarios/sst_m27.toml"), duration_s=2.0, seed=1)
    >>> run.summary["steps"]
    240
    """
    from machgust.gla.controller import as_controller
    from machgust.integrations.jsbsim.cosim import cosim as run_cosim

    if log_path is not None and Path(log_path).exists():  # before the run, not after it
        raise InputError(f"--log: {log_path} already exists; not overwriting it")
    ctl, ctl_file = (None, None) if controller is None else as_controller(controller)
    if dt_s is None:
        dt_s = ctl.dt_s if ctl is not None else 1.0 / 120.0
    pilot = None
    if pilot_csv is not None:
        if not (math.isfinite(duration_s) and duration_s > 0 and math.isfinite(dt_s) and dt_s > 0):
            raise InputError("--duration-s and --dt-s must be > 0")
        pilot = pilot_input(pilot_csv, int(round(duration_s / dt_s)), dt_s)
    r = run_cosim(scenario, aircraft, duration_s, dt_s, seed, discrete_gust_h_ft, elastic=elastic, gust=gust,
                  controller=ctl, elevator_cmd_norm=pilot)
    log = None
    if log_path is not None:
        from machgust.integrations.jsbsim.log import write_cosim_log

        log = str(write_cosim_log(log_path, scenario, r, seed=seed, discrete_gust_h_ft=discrete_gust_h_ft,
                                  duration_s=duration_s, gust=gust, controller=ctl, elevator_cmd_norm=pilot))
    summary = {
        "aircraft": r.aircraft,
        "trim": {"alpha_deg": r.alpha_deg, "throttle": r.throttle, "elevator_deg": r.elevator_deg},
        "steps": r.steps, "dt_s": r.dt_s, "wall_s": r.wall_s,
        "realtime_factor": r.steps * r.dt_s / r.wall_s if r.wall_s > 0 else None,
        "drift": {"altitude_ft": r.drift_altitude_ft, "mach": r.drift_mach},
        "outputs": {n: {"unit": u, "rms": float(np.sqrt(np.mean(r.y[:, i] ** 2))),
                        "peak": float(np.abs(r.y[:, i]).max())}
                    for i, (n, u) in enumerate(zip(r.names, r.units, strict=True))},
        "exchange": r.exchange,
        "log": log,
        "elevator_control": r.elevator_control,
        "elevator_peak_deg": None if r.elevator_rad is None else math.degrees(float(np.abs(r.elevator_rad).max())),
        "controller": None if ctl is None else ctl.summary(ctl_file),
    }
    return Cosimulation(r, summary)


PILOT_COLUMNS = ("t_s", "elevator_cmd_norm")


def pilot_input(path: str | PathLike[str], n: int, dt_s: float) -> np.ndarray:
    """Return the pilot's ``elevator_cmd_norm`` of a CSV (columns :data:`PILOT_COLUMNS`) at the ``n`` steps
    t = i·dt_s, interpolated linearly (its first and last values held outside its times)."""
    from machgust.records.files import read_series_csv

    def header_ok(p: Path, header: list[str], raw: list[str]) -> None:
        if tuple(header) != PILOT_COLUMNS:
            raise InputError(f"{p}:1: columns {raw} must be {','.join(PILOT_COLUMNS)}")

    _, t, v = read_series_csv(path, what="pilot CSV", header_hint="'" + ",".join(PILOT_COLUMNS) + "'",
                              check_header=header_ok)
    if np.abs(v).max() > 1.0:
        raise InputError(f"--pilot-csv: {path}: elevator_cmd_norm must lie in [-1, 1] (JSBSim's normalised command)")
    return np.interp(np.arange(n) * dt_s, t, v[:, 0])


def converge(scenario: Scenario, boxes: Sequence[int] | None = None, *, tolerance: float = 0.01,
             progress: Callable[[str], None] | None = None) -> ConvergenceStudy:
    """Return the grid-convergence study of the scenario: its outputs at several chordwise box counts
    (default: its own, ×1.5 and ×2.25), each output's error estimate and whether it is within ``tolerance``."""
    from machgust.campaigns.converge import check_box_counts, convergence_study

    return convergence_study(scenario, None if boxes is None else check_box_counts(list(boxes)), tolerance,
                             progress=progress)


@dataclass(frozen=True)
class Campaign:
    """A finished load-case campaign: its output folder and the ``sweep`` command's result."""

    out_dir: Path
    summary: dict[str, Any]


def sweep(spec_path: str | PathLike[str], out_dir: str | PathLike[str] | None = None, *, workers: int = 2,
          scheduler: str | None = None) -> Campaign:
    """Run the load cases of a sweep file (a grid of flight conditions over a base scenario) and write
    their tables, envelopes and report into ``out_dir`` (default ``logs/<sweep>-sweep``).

    ``workers``: processes of a local Dask cluster (1 runs serially without Dask); ``scheduler``: the
    address of an existing Dask cluster. A campaign restarted on the same folder skips finished cases.

    Examples
    --------
    >>> import machgust as mg
    >>> study = mg.converge(mg.load_scenario("scenarios/seed_wing_tail_m25.toml"), boxes=(30, 45))
    >>> study.boxes
    (30, 45, 60)

    Examples
    --------
    >>> import tempfile, pathlib, machgust as mg
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> base = pathlib.Path("scenarios/seed_wing_tail_m25.toml").resolve().as_posix()
    >>> spec = f'base = "{base}"', 'run = "psd"', "[grid]", '"flight.mach" = [2.4, 2.6]'
    >>> _ = (folder / "two.toml").write_text("\\n".join(spec) + "\\n")
    >>> mg.sweep(folder / "two.toml", folder / "out", workers=1).summary["n_cases"]
    2
    """
    from machgust.campaigns.campaign import load_sweep
    from machgust.campaigns.distributed import execute_sweep

    if workers < 1:
        raise InputError(f"--workers: {workers} must be ≥ 1")
    spec = load_sweep(Path(spec_path))
    out = Path(out_dir) if out_dir is not None else Path("logs") / f"{spec.name}-sweep"
    return Campaign(out, execute_sweep(spec, out, workers=workers, scheduler=scheduler))
