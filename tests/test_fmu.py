"""FMU export: validation, equality with the Python stepper, internal turbulence statistics, a C host
with no Python, and refusal of bad parameters."""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.fmi3 import FMU3Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from helpers import ROOT, SEED, SST  # noqa: E402
from machgust.gust.turbulence import discretize_filter, turbulence_filter  # noqa: E402
from machgust.integrations.fmu.export import TurbulenceBake, export_fmu, fmi_include_dir  # noqa: E402
from machgust.timedomain.discrete import DiscreteModel, Stepper  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="FMU export needs gcc")

DT = 0.01
SIGMA = 2.0


def synthetic_model(delays=(0.0, 1.3, 2.7), n_x=6, n_y=4, seed=1, other=()) -> DiscreteModel:
    """Return a small stable DiscreteModel with random matrices (fast to export and step); ``other``
    names extra (rigid-body) inputs in rad."""
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.standard_normal((n_x, n_x)))
    a = q @ np.diag(rng.uniform(0.3, 0.9, n_x)) @ q.T
    n_u = len(delays) + len(other)
    return DiscreteModel(DT, a, rng.standard_normal((n_x, n_u)), rng.standard_normal((n_y, n_x)),
                         rng.standard_normal((n_y, n_u)), np.asarray(delays, float), ("w_gust_mps", *other),
                         ("m/s",) + ("rad",) * len(other), tuple(f"y{i}" for i in range(n_y)),
                         ("m", "g", "N", "N*m")[:n_y], tuple(f"x{i}" for i in range(n_x)))


def unit_filter(dt=DT):
    return discretize_filter(turbulence_filter("dryden", 1.0, 300.0, 200.0), dt)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """FMI 2 and 3 exports of the synthetic model, keyed by version: (path, model, filter)."""
    tmp = tmp_path_factory.mktemp("fmu")
    model, filt = synthetic_model(), unit_filter()
    out = {}
    for v in (2, 3):
        r = export_fmu(model, TurbulenceBake(filt, SIGMA, 300.0, "dryden"), tmp / f"syn{v}.fmu", fmi_version=v)
        out[v] = (r.path, model, filt)
    return out


class Slave:
    """The FMI 2 / FMI 3 fmpy slave behind one small interface (real variables only)."""

    def __init__(self, path, instance="inst"):
        self.md = read_model_description(str(path))
        self.v3 = self.md.fmiVersion.startswith("3")
        self.dir = extract(str(path))
        cls = FMU3Slave if self.v3 else FMU2Slave
        token = self.md.instantiationToken if self.v3 else self.md.guid
        self.fmu = cls(guid=token, unzipDirectory=self.dir, modelIdentifier=self.md.coSimulation.modelIdentifier,
                       instanceName=instance)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.outputs = [v.valueReference for v in self.md.modelVariables if v.causality == "output"]
        self.fmu.instantiate()

    def init(self, turbulence=False, seed=0):
        if self.v3:
            self.fmu.enterInitializationMode(startTime=0.0)
            self.fmu.setBoolean([self.vr["turbulence_on"]], [turbulence])
            self.fmu.setInt32([self.vr["seed"]], [seed])
        else:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
            self.fmu.setBoolean([self.vr["turbulence_on"]], [turbulence])
            self.fmu.setInteger([self.vr["seed"]], [seed])
        self.fmu.exitInitializationMode()

    def set(self, name, value):
        (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)([self.vr[name]], [value])

    def y(self):
        return np.array((self.fmu.getFloat64 if self.v3 else self.fmu.getReal)(self.outputs))

    def step(self, t, h):
        self.fmu.doStep(t, h)

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def drive(slave: Slave, w, substeps=1, dt=DT):
    """Return outputs (n, n_y) of the documented co-simulation loop: set w[n], read y[n], doStep.

    With ``substeps`` k > 1 the input is held over communication steps of k·dt."""
    ys = []
    for n in range(0, len(w), substeps):
        slave.set("w_gust_mps", float(w[n]))
        ys.append(slave.y())
        slave.step(n * dt, substeps * dt)
    return np.array(ys)


def drive_inputs(path, inputs: dict[str, np.ndarray], dt: float) -> np.ndarray:
    """Return the outputs (n, n_y) of the FMU at ``path`` over the records ``inputs`` (input name → (n,)):
    each step set every input, read y, doStep ``dt``; the instance is freed at the end."""
    slave = Slave(path)
    slave.init()
    n = len(next(iter(inputs.values())))
    ys = []
    for i in range(n):
        for name, values in inputs.items():
            slave.set(name, float(values[i]))
        ys.append(slave.y())
        slave.step(i * dt, dt)
    slave.free()
    return np.array(ys)


def gust_record(n):
    k = np.arange(n)
    return np.sin(0.05 * k) + 0.3 * np.cos(0.31 * k)


@pytest.mark.parametrize("version", [2, 3])
def test_validates(fmus, version):
    path = fmus[version][0]
    assert validate_fmu(str(path)) == []
    names = set(zipfile.ZipFile(path).namelist())
    assert {"sources/core.c", "sources/rng.c", "sources/model.h", f"sources/fmi{version}.c"} <= names
    md = read_model_description(str(path))
    assert md.defaultExperiment.stepSize == repr(DT) or float(md.defaultExperiment.stepSize) == DT
    units = {v.name: v.declaredType or v.unit for v in md.modelVariables}
    assert units["y1"] == "g" and units["sigma_w_mps"] == "m/s"
    scale = next(v for v in md.modelVariables if v.name == "scale_m")
    assert scale.variability == "constant" and float(scale.start) == 300.0


@pytest.mark.parametrize("version", [2, 3])
def test_external_gust_equals_stepper(fmus, version):
    path, model, _ = fmus[version]
    w = gust_record(400)
    expected = Stepper(model).run(w)
    slave = Slave(path)
    slave.init()
    got = drive(slave, w)
    slave.free()
    assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize("version", [2, 3])
def test_communication_step_is_substepped(fmus, version):
    path, model, _ = fmus[version]
    w = np.repeat(gust_record(100)[::4], 4)  # held over 4 samples, as the FMU holds its input
    expected = Stepper(model).run(w)[::4]
    slave = Slave(path)
    slave.init()
    got = drive(slave, w, substeps=4)
    slave.free()
    assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize("version", [2, 3])
def test_rigid_body_inputs_pass_through(tmp_path, version):
    model = synthetic_model(other=("theta_rad", "h_rad"))
    r = export_fmu(model, TurbulenceBake(unit_filter(), 1.0, 300.0, "dryden"), tmp_path / "o.fmu",
                   fmi_version=version)
    assert validate_fmu(str(r.path)) == []
    w = gust_record(150)
    other = np.column_stack([np.cos(0.02 * np.arange(150)), 0.1 * np.arange(150) / 150])
    stepper = Stepper(model)
    expected = np.array([stepper.step(np.concatenate([[wn], on])) for wn, on in zip(w, other, strict=True)])
    slave = Slave(r.path)
    slave.init()
    got = []
    for n in range(w.size):
        slave.set("w_gust_mps", float(w[n]))
        slave.set("theta_rad", float(other[n, 0]))
        slave.set("h_rad", float(other[n, 1]))
        got.append(slave.y())
        slave.step(n * DT, DT)
    slave.free()
    assert_allclose(np.array(got), expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def test_fmpy_simulate_fmu_without_feedthrough(tmp_path):
    # With every zone delay ≥ 1 sample there is no direct feed-through, so fmpy's own recording order
    # (outputs read after doStep, before the next input is set) gives exactly Stepper's y[n].
    model = synthetic_model(delays=(1.0, 2.4))
    r = export_fmu(model, TurbulenceBake(unit_filter(), 1.0, 300.0, "dryden"), tmp_path / "nf.fmu", fmi_version=3)
    w = gust_record(200)
    signals = np.array(list(zip(np.arange(200) * DT, w, strict=True)), dtype=[("time", float), ("w_gust_mps", float)])
    res = fmpy.simulate_fmu(str(r.path), stop_time=199 * DT, output_interval=DT, input=signals)
    expected = Stepper(model).run(w)
    got = np.column_stack([res[n] for n in model.output_names])
    assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def test_seed_scenario_export_equals_stepper(tmp_path, monkeypatch, seed_scenario, seed_time_model):
    from machgust.cli.fmu import human_export, run_export
    from machgust.timedomain import model as time_model

    sc, tm = seed_scenario, seed_time_model  # the time model at dt = 5 ms
    monkeypatch.setattr(time_model, "build_time_model", lambda *a, **k: tm)  # build once (~10 s)
    args = argparse.Namespace(scenario=sc, output=str(tmp_path / "seed.fmu"), fmi=2, dt_s=0.005)
    result = run_export(args)
    assert result["fmi_version"] == 2 and result["dt_s"] == 0.005 and "wrote" in human_export(result)
    assert validate_fmu(result["path"]) == []
    model = tm.discrete
    assert result["n_states"] == model.n_states
    w = gust_record(600)
    # This model is rounding-sensitive: two float64 evaluations of Stepper.step's arithmetic in different
    # summation orders (numpy/BLAS vs the C loops) differ by ~1e-6 of the peak after 600 steps (measured:
    # numpy 2.9e-6 off an 80-bit long-double run; cond(A) 6.4e11; the rows of the flexible-mode
    # velocities add RFA lag-state terms ~3e6 times larger than their result), so the FMU is held to
    # the extended-precision step loop, and to the bits of the compiled Stepper, which sums in its order.
    zones = model.zone_inputs(w)
    ld = np.longdouble
    a, b, c, d = (m.astype(ld) for m in (model.a, model.b, model.c, model.d))
    x = np.zeros(model.n_states, ld)
    expected = np.empty((w.size, len(model.output_names)))
    for n, u in enumerate(zones.astype(ld)):
        expected[n] = c @ x + d @ u
        x = a @ x + b @ u
    slave = Slave(result["path"])
    slave.init()
    got = drive(slave, w, dt=0.005)
    slave.free()
    err = np.abs(got - expected) / np.abs(expected).max(axis=0)
    assert err.max() < 5e-6, err.max()
    # machgust simulate --gust-csv runs Stepper.run; its compiled recursion (machgust.timedomain._native) adds
    # the same terms in the same column order without FMA, so there the FMU gives the same bits.
    from machgust.timedomain import _native

    if _native.backend() == "c":
        assert np.array_equal(got, Stepper(model).run(w))


def test_sst_fmu_equals_simulate_gust_csv(tmp_path, monkeypatch, sst_scenario, sst_time_model):
    # Criterion, literally: the SST FMU driven through fmpy by an external gust equals
    # `machgust simulate --gust-csv … --output-csv …` on the same gust, every output (1e-9 relative;
    # with the compiled backend the two give the same bits).
    import csv

    from machgust.cli.fmu import run_export
    from machgust.cli.main import main
    from machgust.pipeline import stages
    from machgust.timedomain import _native
    from machgust.timedomain import model as time_model

    sc, tm = sst_scenario, sst_time_model  # the time model at dt = 5 ms
    for module in (time_model, stages):  # build once: the FMU export and `simulate` both use it
        monkeypatch.setattr(module, "build_time_model", lambda *a, **k: tm)
    result = run_export(argparse.Namespace(scenario=sc, output=str(tmp_path / "sst.fmu"), fmi=2, dt_s=0.005))
    n = 800
    w = 1.5 * gust_record(n)
    gust_csv, out_csv = tmp_path / "gust.csv", tmp_path / "out.csv"
    gust_csv.write_text("t_s,w_mps\n" + "".join(f"{k * 0.005!r},{float(wk)!r}\n" for k, wk in enumerate(w)))
    assert main(["simulate", str(SST), "--gust-csv", str(gust_csv),
                 "--output-csv", str(out_csv)]) == 0
    with out_csv.open() as fh:
        rows = list(csv.DictReader(fh))
    names = [nm for nm in tm.discrete.output_names if not nm.startswith("q_")]
    expected = np.array([[float(r[nm]) for nm in names] for r in rows])
    assert expected.shape == (n, len(names))
    slave = Slave(result["path"])
    slave.init()
    got_all = drive(slave, w, dt=0.005)
    slave.free()
    got = got_all[:, [tm.discrete.output_names.index(nm) for nm in names]]
    peak = np.abs(expected).max(axis=0)
    err = np.abs(got - expected) / np.where(peak > 0, peak, 1.0)  # the controls' δ, δ̇ stay 0 here
    if _native.backend() == "c":
        assert err.max() < 1e-9, dict(zip(names, err.max(axis=0), strict=True))
        assert np.array_equal(got, expected)
    else:
        # numpy's summation order (MACHGUST_NO_NATIVE=1): this model's rounding sensitivity (see the
        # seed test above) leaves ~1e-7 of peak between two float64 orders; measured 6.7e-8.
        assert err.max() < 1e-6, dict(zip(names, err.max(axis=0), strict=True))


@pytest.mark.slow
def test_internal_turbulence_rms_in_interval(fmus):
    from machgust.timedomain.timeseries import joint_system, rms_interval, stationary_rms, statistical_bandwidth_hz

    path, model, filt = fmus[2]
    slave = Slave(path)
    slave.init(turbulence=True, seed=7)
    n = 60_000  # the FMU starts stationary: no transient to discard
    ys = np.empty((n, len(model.output_names)))
    for k in range(n):
        ys[k] = slave.y()
        slave.step(k * DT, DT)
    slave.free()
    js = joint_system(model, filt)
    rms = SIGMA * stationary_rms(js)
    lo, hi = rms_interval(rms, statistical_bandwidth_hz(js, DT), n * DT, z=4.0)
    got = np.sqrt(np.mean(ys**2, axis=0))
    assert np.all((got > lo) & (got < hi)), (got, rms, lo, hi)


def test_internal_turbulence_starts_stationary(fmus):
    from machgust.timedomain.timeseries import joint_system, stationary_rms

    path, model, filt = fmus[3]
    n_seeds = 400
    y0 = np.empty((n_seeds, len(model.output_names)))
    slave = Slave(path)
    for seed in range(n_seeds):
        slave.fmu.reset()
        slave.init(turbulence=True, seed=seed)
        y0[seed] = slave.y()
    slave.free()
    rms = SIGMA * stationary_rms(joint_system(model, filt))
    ratio = np.sqrt(np.mean(y0**2, axis=0)) / rms
    assert np.all(np.abs(ratio - 1.0) < 4.0 / np.sqrt(2 * n_seeds)), ratio  # ~4σ of a χ² rms estimate


def test_turbulence_seed_reproducible_and_state_restores(fmus):
    path = fmus[3][0]
    runs = []
    for seed in (3, 3, 4):
        s = Slave(path)
        s.init(turbulence=True, seed=seed)
        s.step(0.0, 50 * DT)
        state = s.fmu.getFMUState()
        a = [s.y()]
        for k in range(20):
            s.step((50 + k) * DT, DT)
            a.append(s.y())
        s.fmu.setFMUState(state)
        s.fmu.freeFMUState(state)
        b = [s.y()]
        for k in range(20):
            s.step((50 + k) * DT, DT)
            b.append(s.y())
        assert np.array_equal(np.array(a), np.array(b))
        runs.append(np.array(a))
        s.free()
    assert np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[0], runs[2])


@pytest.mark.parametrize("version", [2, 3])
def test_bad_parameters_are_refused(fmus, version):
    from fmpy.fmi1 import FMICallException

    slave = Slave(fmus[version][0])
    with pytest.raises(FMICallException):
        slave.set("sigma_w_mps", -1.0)
    slave.init()
    with pytest.raises(FMICallException):
        slave.set("w_gust_mps", float("nan"))
    with pytest.raises(FMICallException):
        slave.step(0.0, 0.0)
    with pytest.raises(FMICallException):
        slave.step(0.0, 1.5 * DT)
    with pytest.raises(FMICallException):
        slave.set("sigma_w_mps", 1.0)  # fixed parameter after initialisation
    slave.set("w_gust_mps", 1.0)  # still usable
    slave.step(0.0, DT)
    assert np.all(np.isfinite(slave.y()))
    slave.free()


def test_c_host_loads_without_python(fmus, tmp_path):
    path, model, _ = fmus[2]
    host = tmp_path / "fmu_host"
    subprocess.run(["gcc", "-O2", "-std=c99", "-Wall", f"-I{fmi_include_dir()}", str(ROOT / "tests" / "fmu_host.c"),
                    "-o", str(host), "-ldl", "-lm"], check=True)
    unzip = tmp_path / "unz"
    zipfile.ZipFile(path).extractall(unzip)
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    lib = unzip / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    n_check = 300
    proc = subprocess.run([str(host), str(lib), md.guid, str(vr["w_gust_mps"]), str(vr["sigma_w_mps"]),
                           str(vr["y0"]), str(len(model.output_names)), repr(DT), str(n_check), "20000"],
                          capture_output=True, text=True, timeout=60, check=True)
    lines = proc.stdout.splitlines()
    rows = np.array([[float(x) for x in ln.split()[2:]] for ln in lines if ln.startswith("y ")])
    expected = Stepper(model).run(gust_record(n_check))
    assert_allclose(rows, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
    fields = {ln.split()[0] + (" " + ln.split()[1] if ln.startswith("bad") else ""): ln.split()[-1] for ln in lines}
    assert all(fields[f"bad {k}"] == "3" for k in ("sigma", "nan", "h0", "hfrac"))  # fmi2Error
    assert float(fields["instances"]) < 1e-12
    assert float(fields["state"]) == 0.0 and float(fields["reset"]) == 0.0
    assert "must be finite and >= 0" in proc.stderr and "integer multiple" in proc.stderr


@pytest.mark.skipif(shutil.which("cmake") is None, reason="fmpy compile needs cmake")
def test_fmpy_rebuilds_from_sources(fmus, tmp_path):
    from fmpy.build import build_platform_binary

    for version in (2, 3):
        path, model, _ = fmus[version]
        unzip = tmp_path / f"v{version}"
        zipfile.ZipFile(path).extractall(unzip)
        for so in unzip.rglob("*.so"):
            so.unlink()
        build = tmp_path / f"build{version}"
        build.mkdir()
        build_platform_binary(unzip, build_dir=build)
        assert list(unzip.rglob("*.so"))


def test_export_never_overwrites_an_existing_file(tmp_path, capsys):
    from machgust.cli.main import main

    target = tmp_path / "mine.fmu"
    target.write_bytes(b"a user's file")
    assert main(["export-fmu", str(SEED), "-o", str(target)]) == 2
    assert "mine.fmu" in capsys.readouterr().err
    assert target.read_bytes() == b"a user's file"


def block_sparse_model(n_dense=7, n_lag=6, n_y=5, seed=3) -> DiscreteModel:
    """Return a stable model shaped like the SST's: lag states that feed only themselves (columns of A
    with the diagonal entry only), an all-zero column, outputs reading a band of states only."""
    rng = np.random.default_rng(seed)
    n_x = n_dense + n_lag
    q, _ = np.linalg.qr(rng.standard_normal((n_dense, n_dense)))
    a = np.zeros((n_x, n_x))
    a[:n_dense, :n_dense] = q @ np.diag(rng.uniform(0.3, 0.9, n_dense)) @ q.T
    a[:, n_dense - 1] = 0.0  # a state that feeds nothing
    a[n_dense:, :n_dense] = 0.1 * rng.standard_normal((n_lag, n_dense))
    a[np.arange(n_dense, n_x), np.arange(n_dense, n_x)] = rng.uniform(0.2, 0.8, n_lag)
    b = rng.standard_normal((n_x, 3))
    c = np.zeros((n_y, n_x))
    c[:2, :n_dense] = rng.standard_normal((2, n_dense))
    c[2:, n_dense:] = rng.standard_normal((n_y - 2, n_lag))
    d = rng.standard_normal((n_y, 3))
    d[0] = 0.0
    return DiscreteModel(DT, a, b, c, d, np.array([0.0, 1.3, 2.7]), ("w_gust_mps",), ("m/s",),
                         tuple(f"y{i}" for i in range(n_y)), ("m",) * n_y, tuple(f"x{i}" for i in range(n_x)))


def test_column_segments_cover_every_nonzero_in_column_order():
    from machgust.integrations.fmu.export import column_segments

    model = block_sparse_model(n_dense=20, n_lag=24)
    for m in (model.a, model.b, model.c, model.d, np.zeros((5, 3))):
        segs = column_segments(m)
        covered = np.zeros(m.shape, bool)
        j_next = 0
        for j0, nc, lo, rows in segs:
            assert j0 >= j_next and nc >= 1 and lo % 4 == 0 and rows % 4 == 0 and rows > 0
            assert lo + rows <= -(-m.shape[0] // 4) * 4
            covered[lo : lo + rows, j0 : j0 + nc] = True
            j_next = j0 + nc
        assert j_next <= m.shape[1]
        assert np.all(covered[m != 0]), "a nonzero entry lies outside every segment"
    # the lag columns (diagonal only) are not multiplied over the full height
    work = sum(nc * rows for _, nc, _, rows in column_segments(model.a))
    assert work < 0.8 * model.a.shape[1] * -(-model.a.shape[0] // 4) * 4


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_is_bitwise_the_column_order_sum(tmp_path, version):
    # The FMU's arithmetic, exact-zero blocks skipped, equals bit for bit a float64 loop that adds
    # every term, zeros included, column after column (no FMA): the skipping and the clones change
    # nothing, and no build contracts a * b + c.
    model = block_sparse_model()
    r = export_fmu(model, TurbulenceBake(unit_filter(), 1.0, 300.0, "dryden"), tmp_path / "bs.fmu",
                   fmi_version=version)
    w = gust_record(300)
    zones = model.zone_inputs(w)

    def column_sum(m, v, acc):
        for j in range(m.shape[1]):
            acc = acc + m[:, j] * v[j]
        return acc

    x = np.zeros(model.n_states)
    expected = np.empty((w.size, len(model.output_names)))
    for n, u in enumerate(zones):
        expected[n] = column_sum(model.d, u, column_sum(model.c, x, np.zeros(len(model.output_names))))
        x = column_sum(model.b, u, column_sum(model.a, x, np.zeros(model.n_states)))
    slave = Slave(r.path)
    slave.init()
    got = drive(slave, w)
    slave.free()
    assert np.array_equal(got, expected)
    assert np.abs(expected[-100:]).max() > 0.1  # a live response, not zeros


def test_bench_fmu_c_host_and_fmpy(fmus, tmp_path):
    from machgust.bench.fmu import compile_bench_host, run_c_host, run_fmpy

    path = fmus[2][0]
    host = compile_bench_host(tmp_path / "bench_host")
    c = run_c_host(host, path, n_steps=2000, repeats=3, workdir=tmp_path)
    assert c["finite"] and c["outputs"] == 4 and c["dt_s"] == DT
    assert len(c["step_wall_s"]) == 3 and len(c["substep_cpu_s"]) == 3
    assert all(t > 0 for t in c["step_wall_s"] + c["substep_wall_s"])
    assert c["steps_per_s"] == pytest.approx(2000 / np.median(c["step_wall_s"]))
    f = run_fmpy(path, n_steps=200, repeats=1)
    assert f["simulate_fmu_steps_per_s"] > 0 and f["slave_loop_steps_per_s"] > 0


def test_bench_fmpy_feeds_every_input_and_keeps_stdout_clean(tmp_path, capfd):
    # An FMU with a command input: fmpy's simulate_fmu is given every input (else it prints a warning per
    # missing one on stdout, where `bench --json` writes its one JSON object).
    from machgust.bench.fmu import run_fmpy

    model = synthetic_model(other=("delta_flap_cmd_rad",))
    r = export_fmu(model, TurbulenceBake(unit_filter(), SIGMA, 300.0, "dryden"), tmp_path / "cmd.fmu")
    capfd.readouterr()
    f = run_fmpy(r.path, n_steps=100, repeats=1)
    assert f["simulate_fmu_steps_per_s"] > 0
    assert capfd.readouterr().out == ""


def _build_wheel(src: Path, out: Path) -> subprocess.CompletedProcess:
    """Build the wheel of the checkout copy ``src`` into ``out``: without build isolation when this
    environment has the build requirements, else with pip's isolated build environment."""
    import importlib.util
    import sys

    import setuptools

    have = importlib.util.find_spec("wheel") is not None and int(setuptools.__version__.split(".")[0]) >= 68
    cmd = [sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "-w", str(out), "-q"]
    return subprocess.run(cmd + (["--no-build-isolation"] if have else []), capture_output=True, text=True,
                          timeout=600, check=False)


@pytest.mark.slow
def test_wheel_ships_the_fmu_sources_and_exports(fmus, tmp_path):
    import sys
    import sysconfig

    from machgust.integrations.fmu.export import FMU_SOURCE_FILES

    # Build from a copy so that no build/ or egg-info lands in the checkout.
    src = tmp_path / "src_copy"
    src.mkdir()
    for f in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / f, src / f)
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.so")
    shutil.copytree(ROOT / "src", src / "src", ignore=ignore)
    shutil.copytree(ROOT / "fmu", src / "fmu", ignore=ignore)
    proc = _build_wheel(src, tmp_path / "wheels")
    offline = ("No matching distribution", "Could not find a version")
    if proc.returncode != 0 and any(m in proc.stderr for m in offline):
        pytest.skip(f"no build requirements available offline: {proc.stderr.strip()[-300:]}")
    assert proc.returncode == 0, proc.stderr
    (wheel,) = (tmp_path / "wheels").glob("machgust-*.whl")
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        data = next(n.split("/")[0] for n in names if n.endswith(".data/data/share/machgust/fmu/core.c"))
        for f in FMU_SOURCE_FILES:
            assert zf.read(f"{data}/data/share/machgust/fmu/{f}") == (ROOT / "fmu" / f).read_bytes(), f
    # A normal (non-editable) install, into a throw-away venv so that this environment's install is
    # never touched, finds them there and exports an FMU; numpy, fmpy, ... come from this environment.
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps", "--no-index",
                    str(wheel)], check=True, capture_output=True, timeout=300)
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                               check=True, capture_output=True, text=True).stdout.strip())
    (site / "zz_host_env.pth").write_text(sysconfig.get_path("purelib") + "\n")  # after the wheel's machgust
    script = (
        "import machgust, machgust.integrations.fmu.export as fe, sys\n"
        "sys.path.insert(0, sys.argv[1]); from test_fmu import synthetic_model, unit_filter\n"
        "print(machgust.__file__); print(fe.fmu_source_dir())\n"
        "r = fe.export_fmu(synthetic_model(), fe.TurbulenceBake(unit_filter(), 1.0, 300.0, 'dryden'), sys.argv[2])\n"
        "print(r.path)\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    out = subprocess.run([str(py), "-c", script, str(ROOT / "tests"), str(tmp_path / "w.fmu")], env=env,
                         capture_output=True, text=True, timeout=300, check=True).stdout.splitlines()
    assert Path(out[0]).resolve().is_relative_to(site.resolve())
    assert Path(out[1]) == (venv / "share" / "machgust" / "fmu").resolve()
    assert validate_fmu(out[2]) == []
