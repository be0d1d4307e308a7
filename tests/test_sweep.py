"""Sweeps: validation before work, serial ≡ Dask bit for bit, a lost worker, resuming, envelopes."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import tomllib
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from helpers import SEED, SWEEP_SST
from machgust.bench.sweep import bench_sweep
from machgust.campaigns.campaign import (
    apply_overrides,
    ellipse,
    ellipse_radius,
    load_envelope,
    load_sweep,
    parse_sweep,
    to_toml,
)
from machgust.campaigns.distributed import (
    case_path,
    execute_sweep,
    run_case_single_thread,
    start_local_cluster,
)
from machgust.cli.sweep import run_sweep
from machgust.errors import InputError
from machgust.scenario.loader import parse_scenario
from machgust.timedomain._blas import _openblas_handles, single_blas_thread

# 12 coarse PSD cases (~0.25 s each on one thread); at −15,000 ft (pressure altitude, dynamic pressure
# about 2.4 times sea level's at these Mach numbers) the short period is unstable, so the sweep also
# carries error rows.
SWEEP_12 = f"""
base = "{SEED.as_posix()}"
run = "psd"
seed = 5
[grid]
"aero.chordwise_boxes" = [16]
"flight.mach" = [2.3, 2.5, 2.7]
"flight.altitude_ft" = [-15000, 65000]
"turbulence.scale_ft" = [2500.0, 5000.0]
"""


def _write(folder: Path, text: str, name: str = "sweep.toml") -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory) -> Path:
    return _write(tmp_path_factory.mktemp("sweep"), SWEEP_12)


@pytest.fixture(scope="module")
def serial(sweep_file, tmp_path_factory) -> tuple[dict, Path]:
    out = tmp_path_factory.mktemp("serial") / "out"
    r = run_sweep(argparse.Namespace(log=str(sweep_file), workers=1, scheduler=None, out=str(out)))
    return r, out


def test_serial_sweep_writes_every_case_table_and_reports(serial):
    r, out = serial
    assert r["n_cases"] == 12 and r["computed"] == 12 and r["skipped"] == 0
    assert r["timing_s"]["mode"] == "serial"
    assert sorted(p.name for p in (out / "cases").iterdir()) == [f"case-{i:05d}.json" for i in range(12)]
    lines = (out / "results.csv").read_text().splitlines()
    assert len(lines) == 13 and lines[0].startswith("case,seed,aero.chordwise_boxes,flight.mach,")
    assert [int(line.split(",")[0]) for line in lines[1:]] == list(range(12))
    assert "timing" not in lines[0] and "wall" not in lines[0]
    seeds = [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(5).spawn(12)]
    assert [int(line.split(",")[1]) for line in lines[1:]] == seeds
    # Unstable cases are rows with the error, not a failed sweep.
    assert {e["case"] for e in r["errors"]} and all("unstable" in e["error"] for e in r["errors"])
    env = r["envelope"]["pivot_bending_Nm.rms"]
    assert env["max"] >= env["min"] > 0 and env["max_case"] not in {e["case"] for e in r["errors"]}
    assert r["critical_cases"]["pivot_shear_N|pivot_bending_Nm"]
    assert all(Path(f).stat().st_size > 0 for f in r["files"]["figures"])
    assert "## Envelope" in (out / "report.md").read_text()


def test_dask_local_cluster_is_bitwise_identical_to_serial(serial, sweep_file, tmp_path):
    r = execute_sweep(load_sweep(sweep_file), tmp_path / "dask", workers=2)
    assert r["timing_s"]["mode"] == "local-cluster" and r["computed"] == 12
    assert 0 < r["timing_s"]["startup_s"] < r["timing_s"]["wall_s"]
    assert (tmp_path / "dask" / "results.csv").read_bytes() == (serial[1] / "results.csv").read_bytes()


def test_a_worker_killed_mid_sweep_loses_no_case(serial, sweep_file, tmp_path):
    pytest.importorskip("distributed")
    cluster, client = start_local_cluster(2)
    with cluster, client:
        pids = client.run(os.getpid)
        killed: list[int] = []

        def kill_one(record):
            # Right after the first result both workers are busy with a case: one is lost mid-case.
            if not killed:
                killed.append(sorted(pids.values())[0])
                os.kill(killed[0], signal.SIGKILL)

        r = execute_sweep(load_sweep(sweep_file), tmp_path / "killed", client=client, on_result=kill_one)
        assert killed and killed[0] not in client.run(os.getpid).values()  # the nanny started a new worker
        # ... and warmed it up like the first ones (the preload runs again on a restart).
        assert all(client.run(_has_warm_modules).values())
    assert r["computed"] == 12
    assert sorted(p.name for p in (tmp_path / "killed" / "cases").iterdir()) == [f"case-{i:05d}.json"
                                                                               for i in range(12)]
    assert (tmp_path / "killed" / "results.csv").read_bytes() == (serial[1] / "results.csv").read_bytes()


def _has_warm_modules() -> bool:
    return "machgust.response.psd" in sys.modules and "machgust.aero.gaf" in sys.modules


def _worker_settings(dask_worker) -> dict:
    import dask

    return {"profile": dask.config.get("distributed.worker.profile.enabled"),
            "profile_callback": "profile" in dask_worker.periodic_callbacks,
            "trim": os.environ.get("MALLOC_TRIM_THRESHOLD_"), "openblas": os.environ.get("OPENBLAS_NUM_THREADS"),
            "warm": _has_warm_modules()}


def _repeated_case_faults(spec, case) -> int:
    """Return the page faults of the third run of a case in this thread (the first two grow the heap)."""
    import resource

    for _ in range(2):
        run_case_single_thread(spec, case)
    before = resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
    run_case_single_thread(spec, case)
    return resource.getrusage(resource.RUSAGE_THREAD).ru_minflt - before


def test_local_cluster_workers_are_warm_unprofiled_and_keep_freed_memory(tmp_path):
    """The two causes of slow cases in Dask workers stay removed, and a worker's first case pays no imports.

    With the worker profiler on, the task's thread is made to hand the GIL to the event loop 100 times a
    second; with the nanny's MALLOC_TRIM_THRESHOLD_, glibc mmaps and unmaps every array above 128 KiB, and a
    repeated case page-faults ~30,000 times where a plain process faults almost never.
    """
    pytest.importorskip("distributed")
    from dataclasses import replace

    sweep = _write(tmp_path, f'base = "{SEED.as_posix()}"\nrun = "psd"\n[[cases]]\n'
                             '"aero.chordwise_boxes" = 30\n"flight.mach" = 2.4\n')
    spec = load_sweep(sweep)
    inherited_trim = os.environ.get("MALLOC_TRIM_THRESHOLD_")
    cluster, client = start_local_cluster(2)
    with cluster, client:
        settings = list(client.run(_worker_settings).values())
        assert len(settings) == 2
        for s in settings:
            assert s == {"profile": False, "profile_callback": False, "trim": inherited_trim, "openblas": "1",
                         "warm": True}
        if inherited_trim is None and sys.platform.startswith("linux"):
            faults = client.submit(_repeated_case_faults, replace(spec, cases=()), spec.cases[0], pure=False).result()
    if inherited_trim is None and sys.platform.startswith("linux"):
        # The same case in a process with the nanny's threshold, on this machine: a page fault per large array
        # per run (~47,000), where an untrimmed worker faults 4-2000 times depending on where its arena's top
        # lies. A fifth of the trimmed count separates the two on any page size and allocator build.
        code = ("import sys; sys.path[:0] = sys.argv[1:2]; from dataclasses import replace; "
                "from test_sweep import _repeated_case_faults, load_sweep; s = load_sweep(sys.argv[2]); "
                "print(_repeated_case_faults(replace(s, cases=()), s.cases[0]))")
        env = dict(os.environ, MALLOC_TRIM_THRESHOLD_="65536")
        out = subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent), str(sweep)], env=env,
                             capture_output=True, text=True, check=True).stdout
        trimmed = int(out.split()[-1])
        assert faults < trimmed / 5, (faults, trimmed)


def test_single_blas_thread_pins_every_openblas_and_restores_it():
    handles = _openblas_handles()
    if not handles:
        pytest.skip("no OpenBLAS loaded")
    before = [get() for _, get in handles]
    seen: list[list[int]] = []
    inner_left = threading.Event()

    def other_thread():
        with single_blas_thread():
            seen.append([get() for _, get in handles])
        inner_left.set()

    with single_blas_thread():
        seen.append([get() for _, get in handles])
        t = threading.Thread(target=other_thread)
        t.start()
        t.join()
        assert inner_left.is_set()
        seen.append([get() for _, get in handles])  # the other thread leaving does not restore ours
    assert seen == [[1] * len(handles)] * 3
    assert [get() for _, get in handles] == before


def test_bench_reports_serial_dask_and_plain_times_of_the_same_cases(tmp_path):
    path = _write(tmp_path, f'base = "{SEED.as_posix()}"\nrun = "psd"\nseed = 3\n[grid]\n'
                            '"aero.chordwise_boxes" = [12]\n"flight.mach" = [2.3, 2.7]\n')
    r = bench_sweep(load_sweep(path), tmp_path / "bench", workers=2, repeats=1)
    assert r["identical"] is True and r["cases"] == 2 and r["workers"] == 2 and len(r["rounds"]) == 1
    one = r["rounds"][0]
    assert one["dask_wall_incl_startup_s"] == pytest.approx(one["dask_startup_s"] + one["dask_wall_excl_startup_s"])
    for key in ("serial_wall_s", "dask_wall_excl_startup_s", "dask_startup_s", "plain_wall_excl_startup_s",
                "speedup_excl_startup", "speedup_incl_startup", "plain_speedup_excl_startup", "dask_vs_plain"):
        assert r[key] > 0, key
    assert r["speedup_incl_startup"] < r["speedup_excl_startup"]
    assert r["speedup_excl_startup"] == pytest.approx(r["serial_wall_s"] / r["dask_wall_excl_startup_s"])
    assert r["overhead_per_case_s"] == pytest.approx((2 * r["dask_wall_excl_startup_s"] - r["serial_wall_s"]) / 2)
    assert len(r["load_avg"]) == 1 and len(r["load_avg"][0]) == 2
    # Both modes wrote the same cases; the plain pool wrote nothing.
    assert sorted(p.name for p in (tmp_path / "bench" / "r0").iterdir()) == ["dask", "serial"]


def test_an_interrupted_sweep_resumes_and_skips_finished_cases(serial, sweep_file, tmp_path):
    out = tmp_path / "resumed"
    (out / "cases").mkdir(parents=True)
    for i in (0, 3, 7, 11):  # as if the sweep had been stopped after these
        shutil.copy(case_path(serial[1] / "cases", i), case_path(out / "cases", i))
    seen = []
    r = execute_sweep(load_sweep(sweep_file), out, workers=1, on_result=lambda rec: seen.append(rec["index"]))
    assert r["skipped"] == 4 and r["computed"] == 8
    assert sorted(seen) == [1, 2, 4, 5, 6, 8, 9, 10]
    assert (out / "results.csv").read_bytes() == (serial[1] / "results.csv").read_bytes()
    # Started again with nothing left: no work, same table.
    assert execute_sweep(load_sweep(sweep_file), out, workers=1)["computed"] == 0


def test_case_files_of_another_sweep_are_refused(serial, tmp_path):
    other = _write(tmp_path, SWEEP_12.replace("seed = 5", "seed = 6"))
    out = tmp_path / "out"
    (out / "cases").mkdir(parents=True)
    shutil.copy(case_path(serial[1] / "cases", 2), case_path(out / "cases", 2))
    with pytest.raises(InputError, match="different sweep"):
        execute_sweep(load_sweep(other), out, workers=1)


@pytest.mark.parametrize(("body", "match"), [
    ('[grid]\n"flight.machh" = [2.5]', r"flight\.machh"),
    ('[grid]\n"flight.mach" = []', r"grid\.flight\.mach: empty list"),
    ('[grid]\n"flight.mach" = ["fast"]', r"flight\.mach"),
    ('[grid]\n"aero.chordwise_boxes" = [16, 2.5]', r"aero\.chordwise_boxes"),
    ('[grid]\n"flight.mach" = [0.8]', r"flight\.mach: 0\.8 is not supersonic"),
    ('[grid]\n"flight.mach.x" = [1]', r"flight\.mach\.x"),
    ('[[cases]]\n"surfaces[5].semispan_m" = 2.0', r"surfaces\[5\]"),
    ('[[cases]]\n"surfaces[1].semispan_m" = -1.0', r"surfaces\[1\]\.semispan_m"),
    ('[grid]\n"flight.mach" = 2.5', r"grid\.flight\.mach: expected a list"),
    ("", "no cases"),
    ('[simulate]\nduration = 3\n[grid]\n"flight.mach" = [2.5]', r"simulate\.duration"),
])
def test_bad_sweep_files_are_rejected_before_any_work(tmp_path, body, match):
    path = _write(tmp_path, f'base = "{SEED.as_posix()}"\nrun = "psd"\nseed = 1\n{body}\n')
    out = tmp_path / "out"
    with pytest.raises(InputError, match=match) as err:
        run_sweep(argparse.Namespace(log=str(path), workers=1, scheduler=None, out=str(out)))
    assert "\n" not in str(err.value)
    assert not out.exists()


@pytest.mark.parametrize(("text", "match"), [
    ('run = "psd"\n[grid]\n"flight.mach" = [2.5]', "base: missing"),
    (f'base = "{SEED.as_posix()}"\nrun = "flutter"\n[grid]\n"flight.mach" = [2.5]', "run: 'flutter'"),
    (f'base = "{SEED.as_posix()}"\nrun = "psd"\nsedd = 1\n[grid]\n"flight.mach" = [2.5]', "sedd: unknown"),
])
def test_bad_top_level_keys(text, match):
    with pytest.raises(InputError, match=match):
        parse_sweep(text, source="x.toml")


def test_cases_table_nested_or_dotted_and_grid_order(tmp_path):
    text = (f'base = "{SEED.as_posix()}"\nrun = "psd"\n[grid]\n"flight.mach" = [2.3, 2.7]\n'
            '"aero.chordwise_boxes" = [12, 16]\n[[cases]]\nflight.altitude_ft = 60000\n')
    spec = parse_sweep(text, source=str(tmp_path / "s.toml"))
    assert [dict(c.overrides) for c in spec.cases] == [
        {"flight.mach": 2.3, "aero.chordwise_boxes": 12}, {"flight.mach": 2.3, "aero.chordwise_boxes": 16},
        {"flight.mach": 2.7, "aero.chordwise_boxes": 12}, {"flight.mach": 2.7, "aero.chordwise_boxes": 16},
        {"flight.altitude_ft": 60000}]
    assert spec.keys == ("flight.mach", "aero.chordwise_boxes", "flight.altitude_ft")


def test_toml_writer_round_trips_the_base_scenario():
    text = SEED.read_text()
    data = tomllib.loads(text)
    assert tomllib.loads(to_toml(data)) == data
    a, b = parse_scenario(text, "a", str(SEED)), parse_scenario(to_toml(data), "a", str(SEED))
    assert (a.flight, a.reference, a.surfaces, a.aero, a.structure) == (b.flight, b.reference, b.surfaces, b.aero,
                                                                       b.structure)
    changed = apply_overrides(data, [("surfaces[1].le_sweep_deg", 30.0), ("turbulence.sigma_w_mps", 2.0)])
    assert changed["surfaces"][1]["le_sweep_deg"] == 30.0 and changed["turbulence"] == {"sigma_w_mps": 2.0}
    assert data["surfaces"][1]["le_sweep_deg"] == 25.0 and "turbulence" not in data  # the base is untouched


def test_ellipse_radius_meets_the_ellipse_points():
    for sx, sy, rho in [(1.0, 2.0, 0.0), (3.0, 0.5, 0.8), (2.0, 2.0, -0.95)]:
        pts = ellipse(sx, sy, rho, n=40)
        phi = np.arctan2(pts[:, 1], pts[:, 0])
        assert_allclose(ellipse_radius(sx, sy, rho, phi), np.hypot(pts[:, 0], pts[:, 1]), rtol=1e-12)
        assert_allclose([pts[:, 0].max(), pts[:, 1].max()], [sx, sy], rtol=2e-2)


def test_envelope_ties_go_to_the_lowest_case():
    recs = [{"index": i, "stats": {"a": v, "ok": True}} for i, v in [(2, 1.0), (0, 1.0), (1, -3.0)]]
    assert load_envelope(recs) == {"a": {"max": 1.0, "max_case": 0, "min": -3.0, "min_case": 1}}


def test_discrete_gust_sweep_reports_peaks_per_gradient(tmp_path):
    path = _write(tmp_path, f'base = "{SEED.as_posix()}"\nrun = "discrete-gust"\nseed = 2\n'
                            '[[cases]]\n"aero.chordwise_boxes" = 16\n"flight.mach" = 2.3\n'
                            '[simulate]\ngust_gradients_ft = [30, 120]\n')
    r = execute_sweep(load_sweep(path), tmp_path / "out", workers=1)
    assert not r["errors"]
    header = (tmp_path / "out" / "results.csv").read_text().splitlines()[0].split(",")
    assert {"pivot_bending_Nm.peak_H30ft", "pivot_bending_Nm.peak_H120ft"} <= set(header)
    assert r["envelope"]["pivot_bending_Nm.peak_H120ft"]["max"] > 0


def test_the_example_sweep_file_is_valid():
    spec = load_sweep(SWEEP_SST)
    assert len(spec.cases) == 9 and spec.run == "psd"


def test_sweep_through_the_command_line(tmp_path, capsys):
    from machgust.cli.main import main

    sweep = tmp_path / "s.toml"
    base = SEED
    sweep.write_text(f'base = "{base}"\nrun = "psd"\nseed = 1\n[grid]\n"aero.chordwise_boxes" = [30]\n'
                     '"flight.mach" = [2.4, 2.5]\n')
    code = main(["sweep", str(sweep), "--workers", "1", "--out", str(tmp_path / "out"), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    r = json.loads(out)
    assert r["n_cases"] == 2 and r["computed"] == 2 and r["errors"] == []
    assert (tmp_path / "out" / "results.csv").read_text().count("\n") == 3
    sweep.write_text(f'base = "{base}"\nrun = "psd"\n[grid]\n"flight.machh" = [2.4]\n')
    assert main(["sweep", str(sweep), "--workers", "1", "--out", str(tmp_path / "bad")]) == 2
    assert "flight.machh" in capsys.readouterr().err and not (tmp_path / "bad").exists()
