"""JSBSim co-simulation: generated aircraft loads and trims; rigid cosim equals plain JSBSim."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest

from helpers import SST
from machgust.errors import InputError, ModelError
from machgust.integrations.jsbsim.cosim import FT, cosim, load_fdm, trim


def test_generated_sst_trims(sst_scenario):
    fdm = load_fdm(sst_scenario, "generated", Path(tempfile.mkdtemp()), 1.0 / 120.0)
    alpha, throttle, elev = trim(fdm, 2.7, 61000.0)
    assert 0.0 < alpha < 10.0 and 0.0 < throttle < 1.0 and abs(elev) < 20.0
    assert fdm["velocities/mach"] == pytest.approx(2.7, abs=1e-6)


def _assert_rigid_cosim_is_plain_jsbsim(scenario, aircraft: str) -> None:
    """`cosim --rigid` (increments off) against plain JSBSim through the same gust at the c.g.: same bits."""
    from machgust.structure.modes import scenario_modal_model

    dt, n = 1.0 / 120.0, 600
    r = cosim(scenario, aircraft, n * dt, dt, discrete_gust_h_ft=300.0, elastic=False)
    fdm = load_fdm(scenario, aircraft, Path(tempfile.mkdtemp()), dt)
    trim(fdm, scenario.flight.mach, scenario.flight.altitude_m / FT)
    nz0 = fdm["accelerations/Nz"]
    delay = scenario_modal_model(scenario).x_cg_m / scenario.flight.velocity_mps / dt
    w_cg = np.interp(np.arange(n) - delay, np.arange(n), r.w_mps, left=0.0)
    y = np.empty(n)
    for i in range(n):
        fdm["atmosphere/gust-down-fps"] = float(-w_cg[i] / FT)
        fdm.run()
        y[i] = fdm["accelerations/Nz"] - nz0
    assert np.abs(y).max() > 0.01 and np.array_equal(y, r.y[:, 0])


def test_rigid_cosim_equals_plain_jsbsim(sst_scenario):
    _assert_rigid_cosim_is_plain_jsbsim(sst_scenario, "generated")


def test_bad_aircraft_and_failed_trim(sst_scenario, concorde_scenario):
    with pytest.raises(InputError, match="generated, Concorde"):
        cosim(sst_scenario, "XB-71", 1.0, elastic=False)
    # The Concorde takes the scenario's mass: the SST's 300 t is beyond its full tanks.
    with pytest.raises(InputError, match="outside what the bundled Concorde weighs"):
        cosim(sst_scenario, "Concorde", 1.0, elastic=False)
    fdm = load_fdm(concorde_scenario, "Concorde", Path(tempfile.mkdtemp()), 1.0 / 120.0)
    with pytest.raises(ModelError, match="trim failed at M 2.7"):
        trim(fdm, 2.7, 61000.0)


def test_concorde_takes_the_structural_mass_and_pitch_inertia(concorde_scenario):
    from machgust.structure.modes import scenario_modal_model

    m = scenario_modal_model(concorde_scenario)
    fdm = load_fdm(concorde_scenario, "Concorde", Path(tempfile.mkdtemp()), 1.0 / 120.0)
    alpha, throttle, elev = trim(fdm, 2.0, 55000.0)
    assert fdm["inertia/mass-slugs"] * 14.59390293720636 == pytest.approx(m.mass_kg, rel=1e-7)
    assert fdm["inertia/iyy-slugs_ft2"] * 1.3558179483314004 == pytest.approx(m.iyy_cg_kgm2, rel=1e-7)
    assert 0.0 < alpha < 5.0 and 0.0 < throttle < 1.0  # measured: 1.92°, 0.928, elevator −6.31°


def test_rigid_concorde_cosim_equals_plain_jsbsim(concorde_scenario):
    _assert_rigid_cosim_is_plain_jsbsim(concorde_scenario, "Concorde")


def test_no_gust_holds_60_s(sst_scenario):
    # Criterion: without gust the trimmed airplane holds |Δh| < 50 ft, |ΔM| < 0.005 over 60 s. JSBSim's own
    # trim (q = 0) climbed V²t²/2R ≈ 350 ft over the round Earth; the round-Earth trim (q₀ = −V/R) measured
    # 2.4 ft, ΔM −9e-6, rigid and elastic.
    for elastic in (False, True):
        r = cosim(sst_scenario, "generated", 60.0, elastic=elastic, gust=False)
        assert abs(r.drift_altitude_ft) < 50.0 and abs(r.drift_mach) < 0.005, (elastic, r.drift_altitude_ft)


def test_no_gust_holds_60_s_concorde(concorde_scenario):
    # The bundled Concorde at M 2.0 / 55,000 ft, 140 t: measured 1.8 ft, ΔM −4e-5, rigid and elastic.
    for elastic in (False, True):
        r = cosim(concorde_scenario, "Concorde", 60.0, elastic=elastic, gust=False)
        assert abs(r.drift_altitude_ft) < 50.0 and abs(r.drift_mach) < 0.005, (elastic, r.drift_altitude_ft)


def test_round_earth_trim_pitches_with_the_horizon(sst_scenario):
    # The trimmed state is the round-Earth equilibrium: q = −V/R relative to the Earth, body
    # accelerations zero, and the attitude then stays on the local horizon (θ constant).
    fdm = load_fdm(sst_scenario, "generated", Path(tempfile.mkdtemp()), 1.0 / 120.0)
    trim(fdm, 2.7, 61000.0)
    v, r = fdm["velocities/vt-fps"], fdm["position/radius-to-vehicle-ft"]
    assert fdm["velocities/q-rad_sec"] == pytest.approx(-v / r, rel=1e-9)
    for p in ("udot-ft_sec2", "wdot-ft_sec2"):
        assert abs(fdm[f"accelerations/{p}"]) < 1e-8
    assert abs(fdm["accelerations/qdot-rad_sec2"]) < 1e-10
    th0 = fdm["attitude/theta-rad"]
    for _ in range(1200):
        fdm.run()
    assert abs(fdm["attitude/theta-rad"] - th0) < 1e-5  # q = 0 instead: θ grows by V t/R = 1.2e-3 in 10 s


def _linear_peaks(scenario, w, dt):
    from machgust.timedomain._blas import single_blas_thread
    from machgust.timedomain.discrete import Stepper
    from machgust.timedomain.model import build_time_model

    with single_blas_thread():  # as cosim() builds it, so that this process builds it once
        dm = build_time_model(scenario, dt_s=dt).discrete
    return dm, Stepper(dm).run(w)


_PEAKS = ("cg_accel_g", "pilot_accel_g", "pivot_shear_N", "pivot_bending_Nm", "pivot_torque_Nm")


def _peak_errors(scenario, aircraft, h_ft, dt=1.0 / 200.0):
    r = cosim(scenario, aircraft, duration_s=4.0, dt_s=dt, discrete_gust_h_ft=h_ft, elastic=True)
    dm, ys = _linear_peaks(scenario, r.w_mps, dt)
    return {name: np.abs(r.y[:, r.names.index(name)]).max() / np.abs(ys[:, dm.output_names.index(name)]).max() - 1.0
            for name in _PEAKS}


def test_concorde_scenario_block_matches_its_linear_model(concorde_scenario):
    # The decomposition on the Concorde scenario (planform, structure, M 2.0) with the generated
    # aircraft, whose JSBSim quasi-steady part is the Mach box's: measured all peaks within 0.16 %.
    for h in (350.0, 100.0):
        err = _peak_errors(concorde_scenario, "generated", h)
        assert all(abs(e) < 0.05 for e in err.values()), (h, err)


@pytest.fixture(scope="module")
def concorde_linearised(concorde_scenario):
    from machgust.integrations.jsbsim.linear import linearised_fdm

    return linearised_fdm(concorde_scenario, "Concorde", 1.0 / 200.0)[0]


def test_linearised_concorde_matches_plain_jsbsim(concorde_scenario, concorde_linearised):
    # JSBSim's rigid Concorde linearised at the cosim trim (machgust.integrations.jsbsim.linear) against plain JSBSim on
    # small inputs from the same trim: 1−cos gusts at the c.g. and 1−cos pulses of the external lift and
    # moment. Measured max |error| / peak over 4 s at dt = 5 ms: q ≤ 2.4 %, θ ≤ 1.3 %, α ≤ 1.1 %,
    # Nz ≤ 0.6 %; at dt = 1 ms the gust cases' q error falls to ≤ 0.5 % (first order in dt: the rest is
    # JSBSim's rectangular-Euler rate integration with its pitch damping −7.9 /s, not the linearisation).
    from machgust.integrations.jsbsim.cosim import cg_gust_down_fps, gust_record
    from machgust.integrations.jsbsim.linear import linearised_fdm, rigid_validation
    from machgust.structure.modes import scenario_modal_model

    lin = concorde_linearised
    iyy = scenario_modal_model(concorde_scenario).iyy_cg_kgm2 / 1.3558179483314004
    assert lin.b[2, 2] * iyy == pytest.approx(1.0, rel=1e-6) and lin.alphadot_residual < 1e-12
    x_cg = scenario_modal_model(concorde_scenario).x_cg_m

    def inputs(kind, dt, n):
        u, t = np.zeros((n, 3)), np.arange(n) * dt
        if kind in (350.0, 100.0):
            u[:, 0] = cg_gust_down_fps(gust_record(concorde_scenario, n, dt, 0, kind), x_cg,
                                       concorde_scenario.flight.velocity_mps, dt)
        else:
            u[:, 1 if kind == "lift" else 2] = np.where(t < 1.0, 0.5 - 0.5 * np.cos(2 * np.pi * t), 0.0) * (
                2e4 if kind == "lift" else 1e6)  # lbf; lbf ft
        return u

    def errors(kind, dt, lin_model):
        r = rigid_validation(concorde_scenario, "Concorde", dt, inputs(kind, dt, int(round(4.0 / dt))), lin_model)
        return {k: np.abs(a - b).max() / np.abs(a).max() for k, (a, b) in r.items()}

    for kind in (350.0, 100.0, "lift", "moment"):
        err = errors(kind, 1.0 / 200.0, lin)
        assert all(e < 0.03 for e in err.values()), (kind, err)
        if kind in (350.0, 100.0):
            fine = errors(kind, 1.0 / 1000.0, linearised_fdm(concorde_scenario, "Concorde", 1.0 / 1000.0)[0])
            assert fine["q-rad_sec"] < 0.35 * err["q-rad_sec"] and all(e < 0.01 for e in fine.values()), (kind, fine)


def _reference_peak_errors(scenario, aircraft, h_ft, lin, dt=1.0 / 200.0):
    from machgust.integrations.jsbsim.linear import linear_reference

    r = cosim(scenario, aircraft, duration_s=4.0, dt_s=dt, discrete_gust_h_ft=h_ft, elastic=True)
    ref = linear_reference(scenario, aircraft, 4.0, dt, discrete_gust_h_ft=h_ft, lin=lin)
    assert np.array_equal(ref.w_mps, r.w_mps)
    return {name: np.abs(r.y[:, r.names.index(name)]).max() / np.abs(ref.y[:, ref.names.index(name)]).max() - 1.0
            for name in _PEAKS}


def test_concorde_one_minus_cosine_peaks_match_the_linear_reference(concorde_scenario, concorde_linearised):
    # Criterion: peaks within 5 % of the linear prediction for the same airplane: JSBSim's Concorde linearised
    # at trim + the machgust block, coupled as cosim couples them (machgust.integrations.jsbsim.linear). Measured: all
    # peaks within 0.18 % at H = 350 and 100 ft. (machgust's standalone linear model has the Mach box's
    # rigid aerodynamics, another airplane: against it H = 350 ft gave pivot bending +8.6 %, cg −6.6 %.)
    for h in (350.0, 100.0):
        err = _reference_peak_errors(concorde_scenario, "Concorde", h, concorde_linearised)
        assert all(abs(e) < 0.05 for e in err.values()), (h, err)


def test_concorde_turbulence_rms_matches_the_linear_reference(concorde_scenario, concorde_linearised):
    # Criterion: rms within the statistical interval or 10 %, whichever is wider. Both runs see the same
    # gust record, so the sampling error is common and the 10 % applies. Measured (120 s): seed 3
    # cg −0.01 %, pivot bending +0.04 %; seed 4 cg −0.10 %, pivot bending −0.02 %.
    from machgust.integrations.jsbsim.linear import linear_reference

    dt = 1.0 / 200.0
    for seed in (3, 4):
        r = cosim(concorde_scenario, "Concorde", duration_s=120.0, dt_s=dt, seed=seed, elastic=True)
        ref = linear_reference(concorde_scenario, "Concorde", 120.0, dt, seed=seed, lin=concorde_linearised)
        for name in ("cg_accel_g", "pivot_bending_Nm"):
            got = r.y[2000:, r.names.index(name)].std()
            want = ref.y[2000:, ref.names.index(name)].std()
            assert abs(got / want - 1.0) < 0.10, (seed, name, got / want - 1.0)


def test_linear_reference_of_the_generated_aircraft_is_the_linear_model(concorde_scenario):
    # Consistency of the reference itself: with the generated aircraft (rigid aero = the Mach box) the
    # linearised JSBSim + block must be machgust's standalone linear model. Measured on the Concorde
    # scenario: peaks within 0.17 % (H = 350, 100 ft), turbulence rms within 0.16 % (seeds 3, 4, 120 s).
    from machgust.integrations.jsbsim.linear import linear_reference, linearised_fdm

    dt = 1.0 / 200.0
    lin = linearised_fdm(concorde_scenario, "generated", dt)[0]
    for h in (350.0, 100.0):
        ref = linear_reference(concorde_scenario, "generated", 4.0, dt, discrete_gust_h_ft=h, lin=lin)
        dm, ys = _linear_peaks(concorde_scenario, ref.w_mps, dt)
        for name in _PEAKS:
            got = np.abs(ref.y[:, ref.names.index(name)]).max()
            want = np.abs(ys[:, dm.output_names.index(name)]).max()
            assert abs(got / want - 1.0) < 0.05, (h, name, got / want - 1.0)
    for seed in (3, 4):
        ref = linear_reference(concorde_scenario, "generated", 120.0, dt, seed=seed, lin=lin)
        dm, ys = _linear_peaks(concorde_scenario, ref.w_mps, dt)
        for name in ("cg_accel_g", "pivot_bending_Nm"):
            got = ref.y[2000:, ref.names.index(name)].std()
            want = ys[2000:, dm.output_names.index(name)].std()
            assert abs(got / want - 1.0) < 0.10, (seed, name, got / want - 1.0)


def test_small_one_minus_cosine_gust_matches_the_linear_simulation(sst_scenario):
    # Bar: peak loads within 5 % of the standalone linear model on the same gust. The block has no
    # direct gust feed-through (its gust columns fall off beyond the GAF table), so its rigid-mode lift
    # answers a gust sample one step later, and JSBSim integrates the rigid body on that: the exchange
    # converges like dt. Measured with the implicit exchange at dt = 1 ms: H = 350 ft within 0.5 %,
    # H = 100 ft within 1.4 %; at 5 ms 350 ft: cg +5.8 %, 100 ft: cg +9.7 %, pivot shear −14 %.
    dt = 1.0 / 1000.0
    for h in (350.0, 100.0):
        r = cosim(sst_scenario, "generated", duration_s=3.0, dt_s=dt, discrete_gust_h_ft=h, elastic=True)
        dm, ys = _linear_peaks(sst_scenario, r.w_mps, dt)
        for name in ("cg_accel_g", "pivot_shear_N", "pivot_bending_Nm", "pivot_torque_Nm", "tail_root_bending_Nm"):
            got = np.abs(r.y[:, r.names.index(name)]).max()
            ref = np.abs(ys[:, dm.output_names.index(name)]).max()
            assert abs(got / ref - 1.0) < 0.05, (h, name)


def test_turbulence_rms_matches_the_linear_simulation(sst_scenario):
    # Measured with the implicit exchange (ḧ, q̇ from the block's own rigid-mode lift and moment in the
    # same step): seed 3 cg +2.0 %, pivot bending +1.4 %; the explicit one (ḧ by differencing JSBSim's ḣ)
    # gave cg +6 %, pivot bending +37 %.
    dt = 1.0 / 200.0
    r = cosim(sst_scenario, "generated", duration_s=120.0, dt_s=dt, seed=3, elastic=True)
    dm, ys = _linear_peaks(sst_scenario, r.w_mps, dt)
    for name in ("cg_accel_g", "pivot_bending_Nm"):
        got = r.y[2000:, r.names.index(name)].std()
        ref = ys[2000:, dm.output_names.index(name)].std()
        assert abs(got / ref - 1.0) < 0.10, name


def test_cosim_json_is_alone_on_stdout():
    # JSBSim's own banner must not reach stdout, where the one JSON object goes.
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "machgust", "cosim", str(SST), "--duration-s", "1", "--rigid",
                          "--json"], capture_output=True, text=True, check=True)
    r = json.loads(out.stdout)
    assert r["aircraft"] == "generated" and r["steps"] == 120


def test_cosim_log_reads_back_and_replays_bit_for_bit(sst_scenario, tmp_path):
    from machgust.integrations.jsbsim.cosim import replay_block
    from machgust.integrations.jsbsim.log import replay_cosim, write_cosim_log
    from machgust.records.runlog import read_run_log
    from machgust.timedomain.statespace import COSIM_INPUTS

    dt, h = 1.0 / 200.0, 350.0
    r = cosim(sst_scenario, "generated", 1.5, dt, discrete_gust_h_ft=h, elastic=True)
    path = write_cosim_log(tmp_path / "run.mcap", sst_scenario, r, seed=0, discrete_gust_h_ft=h, duration_s=1.5)
    lg = read_run_log(path)
    assert lg.kind == "cosim" and lg.samples == r.steps == 300 and not lg.recovered
    assert tuple(lg.inputs) == ("w_gust_mps", *COSIM_INPUTS, "delta_elevator_cmd_rad", "delta_aileron_cmd_rad")
    assert np.array_equal(lg.inputs["w_gust_mps"], r.w_mps) and np.array_equal(lg.inputs["q_radps"], r.u[:, 3])
    assert np.abs(lg.inputs["theta_rad"]).max() > 0 and np.abs(lg.inputs["hddot_mps2"]).max() > 0
    for i, name in enumerate(r.names):
        assert np.array_equal(lg.outputs[name], r.y[:, i])
    assert lg.extra["cosim"]["aircraft"] == "generated" and lg.extra["cosim"]["discrete_gust_h_ft"] == h

    rep = replay_cosim(path)
    assert rep["model_identical"] and rep["block"]["identical"] and rep["rerun"]["identical"], rep
    assert rep["identical"] and rep["max_abs_error"] == 0.0 and rep["problem"] is None

    # The block check compares something: one logged input changed by one ulp changes the outputs.
    u = np.column_stack([lg.inputs[nm] for nm in lg.inputs])
    u[100, 4] = np.nextafter(u[100, 4], np.inf)
    y = replay_block(r.model, u, r.exchange)
    assert np.array_equal(y[:100], r.y[:100]) and not np.array_equal(y[100:], r.y[100:])


def test_rigid_cosim_log_replays_through_jsbsim(sst_scenario, tmp_path):
    from machgust.integrations.jsbsim.log import replay_cosim, write_cosim_log
    from machgust.records.runlog import read_run_log

    r = cosim(sst_scenario, "generated", 1.0, 1.0 / 120.0, discrete_gust_h_ft=300.0, elastic=False)
    path = write_cosim_log(tmp_path / "rigid.mcap", sst_scenario, r, seed=0, discrete_gust_h_ft=300.0, duration_s=1.0)
    lg = read_run_log(path)
    assert tuple(lg.outputs) == ("cg_accel_g",) and np.array_equal(lg.outputs["cg_accel_g"], r.y[:, 0])
    rep = replay_cosim(path)
    assert rep["block"] is None and rep["rerun"]["identical"] and rep["identical"]


def test_compiled_exchange_equals_the_python_loop(sst_scenario):
    from machgust.integrations.jsbsim._native import load
    from machgust.timedomain._native import backend

    if load() is None or backend() != "c":
        pytest.skip("no compiler here: only the Python loop runs")
    kw = {"duration_s": 1.0, "dt_s": 1.0 / 200.0, "seed": 2, "elastic": True}
    rc = cosim(sst_scenario, "generated", exchange="auto", **kw)
    rp = cosim(sst_scenario, "generated", exchange="python", **kw)
    assert (rc.exchange, rp.exchange) == ("c-extension", "python-ctypes")
    assert np.array_equal(rc.u, rp.u) and np.array_equal(rc.y, rp.y)
    assert rc.drift_altitude_ft == rp.drift_altitude_ft and rc.drift_mach == rp.drift_mach


def test_cosim_log_refuses_an_existing_file(tmp_path):
    import subprocess
    import sys

    log = tmp_path / "x.mcap"
    log.write_bytes(b"")
    out = subprocess.run([sys.executable, "-m", "machgust", "cosim", str(SST), "--duration-s", "1", "--rigid",
                          "--log", str(log), "--json"], capture_output=True, text=True)
    assert out.returncode != 0 and "already exists" in out.stderr + out.stdout and log.read_bytes() == b""


def test_replay_command_dispatches_a_cosim_log(tmp_path, capsys):
    # `machgust cosim --log` then `machgust replay` of that log: JSBSim and the block rerun, exit 0.
    import json

    from machgust.cli.main import main

    log = tmp_path / "cosim.mcap"
    assert main(["cosim", str(SST), "--duration-s", "1", "--discrete-gust", "350", "--log", str(log), "--json"]) == 0
    # (in-process, JSBSim's banner can reach the captured stdout; the CLI test above checks a real process)
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["log"] == str(log)
    assert main(["replay", str(log), "--json"]) == 0
    r = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert r["kind"] == "cosim" and r["identical"] and r["max_abs_error"] == 0.0


def test_a_dt_the_block_cannot_take_is_refused(sst_scenario):
    # JSBSim would run at 0.2 s, but the block's fastest oscillatory pole needs dt ≤ ~0.043 s.
    with pytest.raises(ModelError, match=r"--dt-s: 0\.2 s is too coarse"):
        cosim(sst_scenario, "generated", 2.0, dt_s=0.2)


def test_jsbsim_elevator_moves_the_block_elevator_as_in_the_linear_model(sst_scenario):
    # A pilot doublet on JSBSim's pitch command in calm air: JSBSim's elevator is the command of the
    # block's `elevator` control, and the external reactions carry only the block's increment over the
    # generated aircraft's quasi-steady CLδe, CMδe (the Mach box's elevator), so the co-simulation must be
    # the standalone linear model driven by the same elevator history. Bar: every output's history within
    # 3 % of its peak at 5 ms (measured: 1.1 % on the c.g. acceleration and the tail-root shear, the
    # one-step exchange; the others ≤ 0.5 %). Counting the elevator's quasi-steady lift twice would put the
    # c.g. acceleration off by its whole rigid part.
    from machgust.integrations.jsbsim.aircraft import rigid_aero
    from machgust.structure.modes import scenario_modal_model
    from machgust.timedomain.discrete import Stepper
    from machgust.timedomain.model import build_time_model

    sc, dt, dur = sst_scenario, 0.005, 4.0
    n = int(round(dur / dt))
    t = np.arange(n) * dt
    pilot = 0.02 * (((t > 0.2) & (t < 0.7)).astype(float) - ((t >= 0.7) & (t < 1.2)).astype(float))
    r = cosim(sc, "generated", duration_s=dur, dt_s=dt, elastic=True, gust=False, elevator_cmd_norm=pilot)
    assert r.elevator_control == "elevator" and np.abs(r.w_mps).max() == 0.0
    assert np.abs(r.elevator_rad).max() == pytest.approx(0.02 * 0.35, rel=1e-9)  # the FCS's ±0.35 rad range
    model = scenario_modal_model(sc)
    ra = rigid_aero(sc, model.x_cg_m, model.mass_kg)
    assert 0 < ra.cl_de < 0.1 * ra.cl_alpha and ra.cm_de < 0  # the tail flap's own, not the assumed elevon
    dm = build_time_model(sc, dt_s=dt).discrete
    ys = Stepper(dm).run(np.zeros(n), np.column_stack([r.elevator_rad, np.zeros(n)]))
    for name in ("cg_accel_g", "pilot_accel_g", "pivot_shear_N", "pivot_bending_Nm", "pivot_torque_Nm",
                 "tail_root_shear_N", "tail_root_bending_Nm", "tail_root_torque_Nm", "delta_elevator_rad",
                 "hinge_moment_elevator_Nm"):
        got, want = r.y[:, r.names.index(name)], ys[:, dm.output_names.index(name)]
        assert np.abs(got - want).max() < 0.03 * np.abs(want).max(), name


def test_compiled_exchange_equals_the_python_loop_with_a_pilot_input(sst_scenario):
    from machgust.integrations.jsbsim._native import load
    from machgust.timedomain._native import backend

    if load() is None or backend() != "c":
        pytest.skip("no compiler here: only the Python loop runs")
    n = 200
    pilot = np.zeros(n)
    pilot[20:60], pilot[60:100] = 0.02, -0.02
    kw = {"duration_s": 1.0, "dt_s": 1.0 / 200.0, "seed": 2, "elastic": True, "elevator_cmd_norm": pilot}
    rc = cosim(sst_scenario, "generated", exchange="auto", **kw)
    rp = cosim(sst_scenario, "generated", exchange="python", **kw)
    assert (rc.exchange, rp.exchange) == ("c-extension", "python-ctypes")
    assert np.abs(rc.elevator_rad).max() > 0 and np.array_equal(rc.elevator_rad, rp.elevator_rad)
    assert np.array_equal(rc.u, rp.u) and np.array_equal(rc.y, rp.y)


def test_pilot_csv_errors_name_the_file(tmp_path):
    from machgust.pipeline.couplings import pilot_input

    bad = tmp_path / "pilot.csv"
    bad.write_text("t_s,elevator\n0,0\n1,0\n")
    with pytest.raises(InputError, match="t_s,elevator_cmd_norm"):
        pilot_input(bad, 10, 0.1)
    bad.write_text("t_s,elevator_cmd_norm\n0,0\n1,2\n")
    with pytest.raises(InputError, match=r"\[-1, 1\]"):
        pilot_input(bad, 10, 0.1)
    bad.write_text("t_s,elevator_cmd_norm\n0,0\n1,0.5\n")
    assert np.allclose(pilot_input(bad, 12, 0.1), np.minimum(np.arange(12) * 0.05, 0.5))
