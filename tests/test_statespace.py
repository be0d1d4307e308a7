"""State-space model (RFA + gust zones) against the frequency-domain stage, and the time-domain runs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from helpers import SEED
from machgust.aero.table import GustZones, aero_table
from machgust.cli.main import main
from machgust.errors import InputError, ModelError
from machgust.gust.spectra import turbulence_psd
from machgust.gust.turbulence import discretize_filter, turbulence_filter
from machgust.response.frequency import modal_frf
from machgust.response.loads import output_frf
from machgust.timedomain.discrete import DiscreteModel, Stepper, simulate_lti
from machgust.timedomain.model import build_time_model
from machgust.timedomain.statespace import discretize
from machgust.timedomain.timeseries import (
    joint_system,
    rms_interval,
    simulate_turbulence,
    stationary_rms,
    statistical_bandwidth_hz,
)


def test_state_space_frf_matches_the_frequency_domain(sst_scenario, sst_psd, sst_time_model):
    # Criterion: every psd output within 2 % (of its peak) in magnitude and 2° in phase up to twice
    # the highest modal frequency, gust penetration included (zones with delays vs exact GAFs).
    sc, a, tm = sst_scenario, sst_psd, sst_time_model
    # Twice the highest natural frequency is where the GAF table ends (gaf.default_k).
    f_top = 0.995 * 2.0 * max(r.freq_hz for r in a.roots if not r.name.startswith("short"))
    f_top = min(f_top, 0.995 * 2.0 * float(tm.continuous.table.k[-1]) * sc.flight.velocity_mps
                / (2.0 * 2 * math.pi * sc.reference.b_ref_m))
    om = 2 * math.pi * np.linspace(0.05, f_top, 200)
    ref = output_frf(a.system, a.outputs, om, modal_frf(a.system, om))
    got = tm.continuous.frequency_response(om)
    for i, name in enumerate(a.outputs.names):
        g = got[:, tm.continuous.output_names.index(name)]
        r = ref[:, i]
        assert np.max(np.abs(np.abs(g) - np.abs(r))) < 0.02 * np.abs(r).max(), name
        sig = np.abs(r) > 0.05 * np.abs(r).max()
        assert np.max(np.abs(np.degrees(np.angle(g[sig] / r[sig])))) < 2.0, name


def test_state_space_roots_match_p_k(sst_psd, sst_time_model):
    # Criterion: frequency within 1 %, damping ratio within 0.01 of the p-k roots.
    a, tm = sst_psd, sst_time_model
    poles = tm.continuous.poles()
    poles = poles[poles.imag > 1e-6]
    for r in a.roots:
        near = poles[np.argmin(np.abs(np.abs(poles) / (2 * math.pi) - r.freq_hz))]
        assert abs(abs(near) / (2 * math.pi) / r.freq_hz - 1) < 0.01, r.name
        assert abs(-near.real / abs(near) - r.damping_ratio) < 0.01, r.name


def test_state_space_rms_matches_psd(sst_scenario, sst_psd, sst_time_model):
    # rms by frequency integration of the state-space FRF over the PSD stage's own grid and spectrum:
    # within 1 % of `machgust psd`.
    sc, a, tm = sst_scenario, sst_psd, sst_time_model
    om = a.stats.omega
    h = tm.continuous.frequency_response(om)
    turb = a.turbulence
    phi = turbulence_psd(turb.spectrum, om, turb.sigma_w_mps, turb.scale_m, sc.flight.velocity_mps)
    for i, name in enumerate(a.outputs.names):
        g = h[:, tm.continuous.output_names.index(name)]
        rms = math.sqrt(np.trapezoid(np.abs(g) ** 2 * phi, om))
        assert rms == pytest.approx(a.stats.rms[i], rel=0.01), name


@pytest.mark.parametrize("split", ["entering", "receiving"])
def test_gust_zones_add_up_to_the_full_gust_column(split, seed_scenario):
    # Linearity: Σ_z Q_hz(k)·exp(−ik x_z/b) equals the one-zone column with its phase at x = 0, for
    # the generalized forces and the station loads, whichever way the zones are split.
    sc = seed_scenario
    from machgust.aero.coefficients import aero_from_scenario
    from machgust.pipeline import modal_model_of

    model = modal_model_of(sc)
    setup = aero_from_scenario(sc)
    k = np.array([0.0, 0.1, 0.4])
    grid = setup.grid
    length = max(p.x_max for p in grid.panels) - grid.x0
    zones = GustZones.uniform(grid.x0, grid.x0 + length, 5)
    many = aero_table(setup, model, k, zones, 1.0, split=split)
    one = aero_table(setup, model, k, GustZones(np.array([-np.inf, np.inf]), np.array([0.0])), 1.0)
    n_h = model.n_modes
    b = sc.reference.b_ref_m
    summed = np.einsum("khz,kz->kh", many.q[:, :, n_h:],
                       np.exp(-1j * k[:, None] * many.zones.x_ref_m[None, :] / b))
    assert_allclose(summed, one.q[:, :, n_h], rtol=1e-10, atol=1e-10 * np.abs(one.q).max())
    assert_allclose(many.q[:, :, :n_h], one.q[:, :, :n_h], rtol=1e-12, atol=1e-12 * np.abs(one.q).max())
    if split == "receiving":  # the zones' hats are a partition of unity
        x = np.linspace(grid.x0 - 1.0, grid.x0 + length + 1.0, 301)
        chi, dchi = zones.weights(x)
        assert_allclose(chi.sum(axis=0), 1.0, atol=1e-14)
        assert_allclose(dchi.sum(axis=0), 0.0, atol=1e-12)


def small_model(dt=0.01, delays=(0.0, 2.5)):
    """A 2-DOF damped oscillator driven by two delayed gust zones (discretised exactly)."""
    from scipy.linalg import expm

    a = np.array([[0, 1, 0, 0], [-40.0, -0.8, 5.0, 0], [0, 0, 0, 1], [3.0, 0, -400.0, -2.0]])
    b = np.array([[0, 0], [1.0, 0.5], [0, 0], [0.2, 1.0]])
    aug = np.zeros((6, 6))
    aug[:4, :4], aug[:4, 4:] = a * dt, b * dt
    e = expm(aug)
    c = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0], [0, 0.3, 0, 1.0]])
    d = np.array([[0.0, 0.0], [0.0, 0.0], [0.1, 0.2]])
    return DiscreteModel(dt, e[:4, :4], e[:4, 4:], c, d, np.array(delays), ("w_gust_mps",), ("m/s",),
                         ("y1", "y2", "y3"), ("m", "m", "m/s"), ("x1", "x2", "x3", "x4"))


def test_step_by_step_equals_the_batch_path():
    m = small_model()
    rng = np.random.default_rng(3)
    w = rng.standard_normal(500)
    s1 = Stepper(m)
    y_steps = np.array([s1.step([wi]) for wi in w])
    s2 = Stepper(m)
    y_batch = s2.run(w)
    assert_allclose(y_batch, y_steps, rtol=1e-10, atol=1e-12)
    assert_allclose(s2.state, s1.state, rtol=1e-10, atol=1e-12)
    # The batch path continues where it stopped.
    more = rng.standard_normal(50)
    assert_allclose(s2.run(more), np.array([s1.step([wi]) for wi in more]), rtol=1e-10, atol=1e-12)


def test_batch_recursion_equals_explicit_powers():
    # x[k] = A^k x0 + Σ_{j<k} A^{k−1−j} B u[j]: checked against the explicit sum on a short record.
    rng = np.random.default_rng(1)
    a = rng.normal(size=(6, 6))
    a /= 1.05 * np.abs(np.linalg.eigvals(a)).max()
    b, c, d = rng.normal(size=(6, 2)), rng.normal(size=(3, 6)), rng.normal(size=(3, 2))
    u, x0 = rng.normal(size=(40, 2)), rng.normal(size=6)
    y, x_end = simulate_lti(a, b, c, d, u, x0)
    pw = [np.eye(6)]
    for _ in range(40):
        pw.append(a @ pw[-1])
    xs = [pw[k] @ x0 + sum(pw[k - 1 - j] @ b @ u[j] for j in range(k)) for k in range(41)]
    assert_allclose(y, np.array(xs[:40]) @ c.T + u @ d.T, rtol=1e-10, atol=1e-12)
    assert_allclose(x_end, xs[40], rtol=1e-10, atol=1e-12)


def test_same_seed_same_bits():
    m = small_model()
    filt = discretize_filter(turbulence_filter("von_karman", 1.0, 300.0, 200.0), m.dt_s)
    js = joint_system(m, filt)
    r1 = simulate_turbulence(m, filt, js, 2000, np.random.default_rng(7))
    r2 = simulate_turbulence(m, filt, js, 2000, np.random.default_rng(7))
    assert r1.y.tobytes() == r2.y.tobytes() and r1.w.tobytes() == r2.w.tobytes()


@pytest.mark.slow
def test_rms_intervals_cover_the_prediction_at_the_stated_rate():
    # 40 seeds: the 95 % interval must cover the exact stationary rms in at least 33 of 40 runs for
    # every output (binomial: P(X ≤ 32 | n = 40, p = 0.95) ≈ 0.5 %).
    m = small_model()
    filt = discretize_filter(turbulence_filter("von_karman", 1.0, 300.0, 200.0), m.dt_s)
    js = joint_system(m, filt)
    pred = stationary_rms(js)
    n = 12000
    lo, hi = rms_interval(pred, statistical_bandwidth_hz(js, m.dt_s), n * m.dt_s)
    hits = np.zeros(pred.size, int)
    for seed in range(40):
        rec = simulate_turbulence(m, filt, js, n, np.random.default_rng(seed))
        rms = np.sqrt(np.mean(rec.y**2, axis=0))
        hits += (rms >= lo) & (rms <= hi)
    assert np.all(hits >= 33), hits


def test_stationary_start_has_the_stationary_variance():
    # The first sample of many records must already have the stationary variance (no transient).
    m = small_model()
    filt = discretize_filter(turbulence_filter("dryden", 1.0, 300.0, 200.0), m.dt_s)
    js = joint_system(m, filt)
    first = np.array([simulate_turbulence(m, filt, js, 2, np.random.default_rng(s)).y[0] for s in range(4000)])
    pred = stationary_rms(js)
    # Sample variance of 4000 normal draws: relative standard error √(2/4000) ≈ 2.2 %; bar 4.5σ.
    assert_allclose(np.sqrt(np.mean(first**2, axis=0)) / pred, 1.0, atol=0.05)


def test_too_coarse_dt_is_refused(sst_time_model):
    with pytest.raises(ModelError, match="--dt-s"):
        discretize(sst_time_model.continuous, 0.2)


def test_simulate_cli_turbulence_gust_csv_and_discrete_gust(tmp_path, capsys):
    code = main(["simulate", str(SEED), "--duration-s", "20", "--seed", "3", "--json",
                 "--output-csv", str(tmp_path / "out.csv")])
    out, err = capsys.readouterr()
    assert code == 0, err
    r = json.loads(out)
    assert r["samples"] == round(20.0 / r["dt_s"]) and r["seed"] == 3
    cg = r["outputs"]["cg_accel_g"]
    assert set(cg) >= {"unit", "rms_time", "rms_psd", "rms_psd_exact", "ci95", "within", "peak"}
    header = (tmp_path / "out.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["t_s", "w_gust_mps", "cg_accel_g"]
    # Feed the recorded gust back as a CSV: the deterministic path must accept it.
    data = np.loadtxt(tmp_path / "out.csv", delimiter=",", skiprows=1)
    csv = tmp_path / "gust.csv"
    csv.write_text("t_s,w_mps\n" + "\n".join(f"{float(t)!r},{float(w)!r}" for t, w in data[:400, :2]) + "\n")
    assert main(["simulate", str(SEED), "--gust-csv", str(csv), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["samples"] == 400
    assert main(["simulate", str(SEED), "--discrete-gust", "30,350", "--json"]) == 0
    gusts = json.loads(capsys.readouterr().out)["discrete_gusts"]
    assert [g["h_ft"] for g in gusts] == pytest.approx([30.0, 350.0])
    assert all(g["peak"]["cg_accel_g"] > 0 for g in gusts)


def test_simulate_bad_input(tmp_path, capsys):
    assert main(["simulate", str(SEED), "--duration-s", "0"]) == 2
    assert "--duration-s" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,w_mps\n0,1\n0.01,nan\n")
    assert main(["simulate", str(SEED), "--gust-csv", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("machgust: error:") and "Traceback" not in err


def test_zone_inputs_need_nonnegative_delays():
    with pytest.raises(InputError, match="zone_delay_samples"):
        small_model(delays=(-1.0, 0.0))


def test_simulate_logs_replay_bit_for_bit(tmp_path, capsys):
    # Every kind of run writes an MCAP log that `machgust replay` reproduces exactly.
    gust = tmp_path / "gust.csv"
    t = np.arange(300) * 0.005
    gust.write_text("t_s,w_mps\n" + "\n".join(f"{float(a)!r},{float(np.sin(7 * a))!r}" for a in t) + "\n")
    runs = {
        "turb.mcap": ["--duration-s", "4", "--seed", "11"],
        "gust.mcap": ["--gust-csv", str(gust)],
        "dg.mcap": ["--discrete-gust", "30,120"],
    }
    for name, extra in runs.items():
        log = tmp_path / name
        assert main(["simulate", str(SEED), *extra, "--log", str(log), "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["log"] == str(log)
        assert main(["replay", str(log), "--json"]) == 0
        r = json.loads(capsys.readouterr().out)
        assert r["identical"] is True and r["max_abs_error"] == 0.0, name


def test_minimum_state_reaches_roger_with_fewer_states(seed_time_model):
    # Criterion: minimum-state reaches the 4-lag Roger fit's max error with fewer aerodynamic states.
    from machgust.timedomain.model import compare_fits

    tm = seed_time_model
    c = compare_fits(tm.continuous.table)
    assert c["minimum_state"]["states"] is not None, c
    assert c["minimum_state"]["states"] < c["roger"]["states"]
    assert c["minimum_state"]["max_rel_error"] <= c["roger"]["max_rel_error"]
    assert c["roger"]["max_rel_error"] <= c["roger"]["heuristic_max_rel_error"]


@pytest.mark.slow
@pytest.mark.parametrize(("which", "states"), [("seed", 12), ("sst", 28)])
def test_minimum_state_time_model_is_stable_within_2pct_with_fewer_aero_states(which, states, request):
    # The minimum-state time model (one fit of every row's motion columns, ``states`` shared states; the
    # gust on the tap line): stable, each fitted element within 2 % of its max over the table (and the
    # aircraft's GAFs likewise), with fewer aerodynamic states than the default Roger model. Measured:
    # seed 0.96 % with 36 against 120; SST 1.62 % with 112 against 140 (8 states: 9.6 %, 24: 1.99 %).
    from machgust.timedomain.model import fit_summary

    sc = request.getfixturevalue(f"{which}_scenario")
    roger = fit_summary(request.getfixturevalue(f"{which}_time_model"))
    r = fit_summary(build_time_model(sc, method="minimum-state", n_lags=states))
    assert r["stable"] and r["method"] == "minimum-state"
    assert r["max_rel_error"] <= 0.02 and r["gaf_max_rel_error"] <= 0.02, r["max_rel_error"]
    assert r["n_aero_states"] < roger["n_aero_states"], (r["n_aero_states"], roger["n_aero_states"])


def test_control_state_space_has_named_signals(sst_time_model):
    import control

    ss = sst_time_model.continuous
    sys = ss.to_control()
    assert isinstance(sys, control.StateSpace)
    assert list(sys.output_labels) == list(ss.output_names)
    assert sys.input_labels[0] == "w_zone_1_mps" and list(sys.state_labels) == list(ss.state_names)
    dsys = sst_time_model.discrete.to_control()
    assert dsys.dt == sst_time_model.discrete.dt_s
    # One zone at a time: the transfer function of input z equals the model's response to that zone.
    w = 2 * math.pi * 1.3
    h = sys(1j * w)
    eye = np.eye(ss.a.shape[0])
    assert_allclose(h, ss.c @ np.linalg.solve(1j * w * eye - ss.a, ss.b) + ss.d, rtol=1e-10)


def test_mil_filter_and_spectral_synthesis_runs(tmp_path, capsys):
    # The MIL-HDBK filter is checked against its own spectrum; spectral synthesis against the exact one.
    for model in ("mil", "synthesis"):
        log = tmp_path / f"{model}.mcap"
        assert main(["simulate", str(SEED), "--duration-s", "20", "--turbulence-model", model,
                     "--log", str(log), "--json"]) == 0
        r = json.loads(capsys.readouterr().out)
        assert r["turbulence_model"] == model
        cg = r["outputs"]["cg_accel_g"]
        if model == "synthesis":
            assert cg["rms_psd"] == cg["rms_psd_exact"]
        else:  # the MIL filter loses high-frequency power: its own prediction sits below the exact one
            assert cg["rms_psd"] < cg["rms_psd_exact"]
        assert main(["replay", str(log), "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["identical"] is True


def test_compiled_and_numpy_recursions_agree(monkeypatch):
    # The compiled loop (when gcc is there) and the numpy loop compute the same recursion.
    from machgust.timedomain import _native

    m = small_model()
    u = np.random.default_rng(5).standard_normal((3000, 2))
    y_fast, x_fast = simulate_lti(m.a, m.b, m.c, m.d, u, np.ones(4))
    monkeypatch.setattr(_native, "_lib", None)
    monkeypatch.setattr(_native, "_tried", True)
    assert _native.backend() == "numpy"
    y_np, x_np = simulate_lti(m.a, m.b, m.c, m.d, u, np.ones(4))
    assert_allclose(y_fast, y_np, rtol=1e-12, atol=1e-14)
    assert_allclose(x_fast, x_np, rtol=1e-12, atol=1e-14)


def test_cosim_block_reproduces_the_free_model_given_its_rigid_motion(seed_scenario):
    # The co-simulation block (rigid plunge and pitch as inputs) fed the free model's own rigid motion
    # must give the free model's flexible response and loads, and its lift must equal m·ḧ.
    # The bar is 0.5 % at dt = 1 ms (the rigid inputs are held over each step).
    from machgust.gust.discrete import one_minus_cosine
    from machgust.pipeline import modal_model_of
    from machgust.timedomain import statespace as S

    sc = seed_scenario
    dt = 0.001
    tm = build_time_model(sc, dt_s=dt)
    free = tm.continuous
    model = modal_model_of(sc)
    b, u = sc.reference.b_ref_m, sc.flight.velocity_mps
    blk = S.assemble_cosim(model, free.table, free.aero, b_ref_m=b, velocity_mps=u)
    dfree = S.discretize(free, dt)
    dblk = S.discretize(blk, dt, other_inputs=tuple(zip(S.COSIM_INPUTS, S.COSIM_UNITS, strict=True)))
    w = one_minus_cosine(np.arange(3000) * dt, 30.0, 5.0, u)
    st = Stepper(dfree)
    xs, ys = [], []
    for wi in w:
        xs.append(st.state)
        ys.append(st.step([wi]))
    xs, ys = np.array(xs), np.array(ys)
    names = dfree.state_names
    i_th, i_hd, i_q = names.index("q_pitch"), names.index("qdot_plunge"), names.index("qdot_pitch")
    # The free model's rigid accelerations just after t_n: the zones then read the held gust sample
    # w[n − ⌈τ_z/dt⌉] (the discretisation holds the samples and delays them exactly).
    lag = np.ceil(free.zone_delays_s / dt - 1e-9).astype(int)
    idx = np.arange(w.size)[:, None] - lag[None, :]
    zone_gusts = np.where(idx >= 0, w[np.clip(idx, 0, None)], 0.0)
    xdot = xs @ free.a.T + zone_gusts @ free.b.T
    v = np.column_stack([xs[:, i_th] / b, xs[:, i_hd], xs[:, i_q] / b, xdot[:, i_hd], xdot[:, i_q] / b])
    yb = Stepper(dblk).run(w, v)
    for name in ("cg_accel_g", "pivot_bending_Nm", "pivot_torque_Nm", "tail_root_bending_Nm", "q_flex1_m"):
        a = ys[:, dfree.output_names.index(name)]
        c = yb[:, dblk.output_names.index(name)]
        assert np.abs(a - c).max() < 0.005 * np.abs(a).max(), name
    lift = yb[:, dblk.output_names.index("lift_N")]
    m_hdd = model.gen_mass[0] * xdot[:, i_hd]
    assert np.abs(lift - m_hdd).max() < 0.005 * np.abs(m_hdd).max()


def test_compiled_step_equals_the_python_step():
    from machgust.timedomain._native import compiled_stepper

    m = small_model()
    fast = compiled_stepper(m)
    assert fast is not None, "gcc is part of the set-up: the compiled stepper must build"
    slow = Stepper(m)
    w = np.random.default_rng(2).standard_normal(300)
    assert_allclose([fast.step([x]) for x in w], [slow.step([x]) for x in w], rtol=1e-13, atol=1e-15)
    assert_allclose(fast.state, slow.state, rtol=1e-13, atol=1e-15)


def test_beyond_gaf_fraction_is_the_variance_share_above_the_table(sst_scenario, sst_time_model):
    # The time model's share of variance above the GAF table's last frequency, checked against an
    # independent integration on a uniform grid (exact spectrum, continuous model, to Nyquist).
    from machgust.timedomain.simulation import exact_spectrum_rms as _exact_spectrum

    sc, tm = sst_scenario, sst_time_model
    rms, _, beyond = _exact_spectrum(tm)
    top = float(tm.continuous.table.k[-1]) * sc.flight.velocity_mps / (2 * math.pi * sc.reference.b_ref_m)
    assert tm.gaf_top_hz == pytest.approx(top, rel=1e-12)
    f = np.linspace(1e-4, 0.5 / tm.dt_s, 40001)
    t = tm.turbulence
    g = np.abs(tm.continuous.frequency_response(2 * math.pi * f)) ** 2 * turbulence_psd(
        t.spectrum, 2 * math.pi * f, t.sigma_w_mps, t.scale_m, sc.flight.velocity_mps)[:, None]
    total = np.trapezoid(g, f, axis=0)
    above = np.trapezoid(g[f > top], f[f > top], axis=0)
    assert np.all((beyond >= 0) & (beyond <= 1))
    reached = total > 0  # the control deflections: no gust response without a law in the loop
    assert_allclose(beyond[reached], above[reached] / total[reached], atol=5e-3)
    assert np.all(beyond[~reached] == 0)
    # and the rms is the whole integral (the low-frequency end below 1e-4 Hz carries nothing)
    assert_allclose(rms, np.sqrt(total * 2 * math.pi), rtol=5e-3)


def test_gaf_element_errors_of_the_delayed_zone_sum():
    from machgust.timedomain.statespace import gaf_element_errors

    rng = np.random.default_rng(4)
    n_k, n_h, n_z, b = 7, 2, 3, 2.0
    k = np.linspace(0.0, 1.0, n_k)
    x = np.array([0.5, 2.0, 4.0])
    q = rng.standard_normal((n_k, n_h, n_h + n_z)) + 1j * rng.standard_normal((n_k, n_h, n_h + n_z))
    assert_allclose(gaf_element_errors(q, q, k, x, b, n_h), 0.0, atol=0.0)
    # An error δ on zone 2 of row 1 at one k shows in Q_1g as |δ| / max|Q_1g|, nowhere else.
    q_fit = q.copy()
    q_fit[3, 1, n_h + 1] += 0.01
    e = gaf_element_errors(q, q_fit, k, x, b, n_h)
    q_g = np.einsum("khz,kz->kh", q[:, :, n_h:], np.exp(-1j * k[:, None] * x[None, :] / b))
    assert e[1, n_h] == pytest.approx(0.01 / np.abs(q_g[:, 1]).max(), rel=1e-12)
    assert np.count_nonzero(e) == 1


def test_fit_command_json_contract(capsys):
    assert main(["fit", str(SEED), "--lags", "4", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    for key in ("method", "lags", "n_states", "n_aero_states", "max_rel_error", "rms_rel_error", "elements",
                "gaf_max_rel_error", "gaf_elements", "stable", "poles"):
        assert key in r, key
    assert r["method"] == "roger" and len(r["lags"]) == 4 and r["stable"] is True
    n_h = max(el["i"] for el in r["elements"]) + 1
    assert {(el["i"], el["j"]) for el in r["gaf_elements"]} == {(i, j) for i in range(n_h) for j in range(n_h + 1)}
    assert r["max_rel_error"] == pytest.approx(max(el["max_rel_error"] for el in r["elements"]))
    assert r["gaf_max_rel_error"] == pytest.approx(max(el["max_rel_error"] for el in r["gaf_elements"]))
    # the mode columns are the same elements in both lists
    zone = {(el["i"], el["j"]): el["max_rel_error"] for el in r["elements"]}
    for el in r["gaf_elements"]:
        if el["j"] < n_h:
            assert el["max_rel_error"] == pytest.approx(zone[(el["i"], el["j"])], rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("which", ["sst", "seed"])
@pytest.mark.parametrize("threads", [1, 2])
def test_modal_batch_path_matches_extended_precision(which, threads, request):
    # The turbulence batch path runs in eigenvector coordinates of the balanced A; its rounding,
    # ~cond(V)·ε times the outputs' cancellation, is checked against an 80-bit run of the dense
    # recursion, 20k steps from a gust's state, with the eigen-decomposition computed under 1 and 2
    # BLAS threads. Measured with the gust tap line: SST 1.1e-11 / 8.7e-12 (cond 6e3), seed
    # 6.5e-12 (cond 370) of each output's peak.
    from threadpoolctl import threadpool_limits

    from machgust.timedomain.discrete import modal_form, simulate_modal
    from machgust.timedomain.gust_batch import MIN_RECORD_IMPULSES, gust_plan, simulate_gust_record

    tm = request.getfixturevalue(f"{which}_time_model")
    dm = tm.discrete
    rng = np.random.default_rng(5)
    n = 20_000
    w = rng.standard_normal(n + 5000)
    u = dm.with_other(dm.zone_inputs(w[5000:], w[5000 - dm.history : 5000]))  # commands (if any) at 0
    x0 = simulate_lti(dm.a, dm.b, dm.c, dm.d, dm.with_other(dm.zone_inputs(w[:5000])),
                      np.zeros(dm.n_states))[1]  # a gust's state
    ld = np.longdouble
    a, b, c, d = (m.astype(ld) for m in (dm.a, dm.b, dm.c, dm.d))
    x = x0.astype(ld)
    ref = np.empty((n, dm.c.shape[0]))
    bu, du = u.astype(ld) @ b.T, u.astype(ld) @ d.T
    for k in range(n):
        ref[k] = c @ x + du[k]
        x = a @ x + bu[k]
    dm.meta.pop("_modal_form", None)
    dm.meta.pop("_gust_plan", None)
    with threadpool_limits(threads):
        form = modal_form(dm)
        assert form is not None and form.condition < 1e5
        y_modal, x_modal = simulate_modal(dm, u, x0)
        # the path of turbulence records, its impulse responses short enough for the FFT on 20k steps
        plan = gust_plan(dm, max_lags=4096)
        assert plan is not None and MIN_RECORD_IMPULSES * plan.lags <= n
        y_fft, x_fft = simulate_gust_record(dm, w[5000:], x0, w[5000 - dm.history : 5000], max_lags=4096)
    dm.meta.pop("_modal_form", None)
    dm.meta.pop("_gust_plan", None)
    peak = np.abs(ref).max(axis=0)
    assert np.all(y_modal[:, peak == 0] == 0)  # the control deflections, the commands held at 0
    for y, x_end in ((y_modal, x_modal), (y_fft, x_fft)):
        assert np.all(np.abs(y[:, peak == 0]) < 1e-14 * peak.max())
        err = np.abs(y - ref).max(axis=0)[peak > 0] / peak[peak > 0]
        assert err.max() < 1e-8, dict(zip(np.array(dm.output_names)[peak > 0], err, strict=True))
        assert np.max(np.abs(x_end - x.astype(float))) < 1e-8 * np.abs(x.astype(float)).max()


def test_modal_form_falls_back_on_a_defective_matrix_and_follows_the_model():
    from machgust.timedomain.discrete import modal_form, simulate_modal

    def model(a):
        return DiscreteModel(0.01, a, np.array([[1.0], [0.5]]), np.array([[1.0, 0.0]]), np.array([[0.1]]),
                             np.array([0.0]), ("w_gust_mps",), ("m/s",), ("y",), ("-",), ("x1", "x2"))

    jordan = model(np.array([[0.9, 1.0], [0.0, 0.9]]))  # defective: no eigenvector basis
    assert modal_form(jordan) is None
    u = np.random.default_rng(1).standard_normal((300, 1))
    y, _ = simulate_modal(jordan, u, np.zeros(2))
    assert np.array_equal(y, simulate_lti(jordan.a, jordan.b, jordan.c, jordan.d, u, np.zeros(2))[0])
    rot = model(np.array([[0.9, 0.2], [-0.2, 0.9]]))  # one complex pair
    form = modal_form(rot)
    assert form is not None and form.lam_pair.size == 1 and form.lam_real.size == 0
    y, x = simulate_modal(rot, u, np.array([0.3, -0.1]))
    y_ref, x_ref = simulate_lti(rot.a, rot.b, rot.c, rot.d, u, np.array([0.3, -0.1]))
    assert_allclose(y, y_ref, rtol=1e-12, atol=1e-12)
    assert_allclose(x, x_ref, rtol=1e-12, atol=1e-12)
    # a copy that shares meta but not A gets its own form
    other = DiscreteModel(**{**{f: getattr(rot, f) for f in rot.__dataclass_fields__}, "a": rot.a * 0.5})
    assert modal_form(other) is not form and modal_form(other).lam_pair[0] == pytest.approx(0.5 * (0.9 + 0.2j))


def test_roger_minimax_recovers_a_known_row():
    from machgust.timedomain import rfa

    k = np.linspace(0.0, 1.2, 40)
    lags = np.array([0.2, 0.7, 2.0, 5.0])
    rng = np.random.default_rng(3)
    a = rng.standard_normal((7, 1, 3))
    a[1:3, :, 2] = 0.0  # a gust-like column: no A1, A2
    p = 1j * k
    basis = np.column_stack([np.ones_like(k), p, p * p, p[:, None] / (p[:, None] + lags)])
    q = np.einsum("kt,tij->kij", basis, a)
    fit = rfa.fit_roger_minimax(q, k, n_lags=4, no_a2=np.array([False, False, True]),
                                no_a1=np.array([False, False, True]))
    assert fit.errors.max_rel_error < 1e-3
    assert_allclose(rfa.evaluate(fit, k), q, atol=1e-3 * np.abs(q).max())


@pytest.mark.xfail(strict=True, reason="on the edge-blended Mach box's SST table (100 boxes) the 4-lag minimax fit's "
                   "tail-root torque FRF phase is 2.08° against the 2° bar")
def test_four_lag_minimax_fit_meets_every_element_and_the_frf_bars(sst_scenario, sst_psd):
    # Criteria with Roger ≤ 4 lags: every element of the generalized-force rows (modes and gust
    # zones, receiving split) within 1 % of its own max (measured 0.84 %), the aircraft's GAF matrix
    # [Q_ij | Q_ig] likewise, a stable model, and every psd output's FRF within 2 % / 2°
    # (measured 0.91 % / 1.74°).
    from machgust.timedomain import rfa
    from machgust.timedomain.statespace import gaf_element_errors

    sc, a = sst_scenario, sst_psd
    tm = build_time_model(sc, method="roger-minimax", n_lags=4, zone_split="receiving")
    ss = tm.continuous
    assert ss.is_stable() and np.asarray(ss.fit.lags).shape == (ss.table.n_modes, 4)
    assert ss.fit.errors.max_rel_error < 0.01
    n_h = ss.table.n_modes
    q = ss.table.q[:, :n_h]
    q_fit = rfa.evaluate(ss.fit, ss.table.k) * np.abs(q).max(axis=(0, 2))[None, :, None]
    assert gaf_element_errors(q, q_fit, ss.table.k, ss.table.zones.x_ref_m, sc.reference.b_ref_m, n_h).max() < 0.01
    f_top = 0.995 * 2.0 * max(r.freq_hz for r in a.roots if not r.name.startswith("short"))
    f_top = min(f_top, 0.995 * 2.0 * float(ss.table.k[-1]) * sc.flight.velocity_mps
                / (2.0 * 2 * math.pi * sc.reference.b_ref_m))
    om = 2 * math.pi * np.linspace(0.05, f_top, 200)
    ref = output_frf(a.system, a.outputs, om, modal_frf(a.system, om))
    got = ss.frequency_response(om)
    for i, name in enumerate(a.outputs.names):
        g, r = got[:, ss.output_names.index(name)], ref[:, i]
        assert np.max(np.abs(np.abs(g) - np.abs(r))) < 0.02 * np.abs(r).max(), name
        sig = np.abs(r) > 0.05 * np.abs(r).max()
        assert np.max(np.abs(np.degrees(np.angle(g[sig] / r[sig])))) < 2.0, name
    poles = ss.poles()
    poles = poles[poles.imag > 1e-6]
    for r in a.roots:  # frequency within 1 %, damping ratio within 0.01 of the p-k roots
        near = poles[np.argmin(np.abs(np.abs(poles) / (2 * math.pi) - r.freq_hz))]
        assert abs(abs(near) / (2 * math.pi) / r.freq_hz - 1) < 0.01, r.name
        assert abs(-near.real / abs(near) - r.damping_ratio) < 0.01, r.name
    turb = a.turbulence  # rms by frequency integration within 1 % of `machgust psd`
    h = ss.frequency_response(a.stats.omega)
    phi = turbulence_psd(turb.spectrum, a.stats.omega, turb.sigma_w_mps, turb.scale_m, sc.flight.velocity_mps)
    for i, name in enumerate(a.outputs.names):
        rms = math.sqrt(np.trapezoid(np.abs(h[:, ss.output_names.index(name)]) ** 2 * phi, a.stats.omega))
        assert rms == pytest.approx(a.stats.rms[i], rel=0.01), name


def test_bench_runs_the_time_model_with_its_command_inputs(sst_scenario):
    # The SST's time model has command inputs (its [[controls]]): the bench's batch, dense, peer and
    # step paths are all fed every input (the commands held at 0), and report positive times.
    from machgust.bench.core import bench_timedomain

    r = bench_timedomain(sst_scenario, hours=0.002, repeats=1)
    for key in ("batch_s", "batch_dense_s", "forced_response_s", "turbulence_s"):
        assert r[key] > 0 and math.isfinite(r[key]), (key, r[key])


def test_cosim_block_with_controls_is_the_free_model_given_its_rigid_motion(sst_scenario, sst_time_model,
                                                                          monkeypatch):
    # In frequency, exactly: the co-simulation block fed the free model's own rigid motion (θ, ḣ, q, ḧ,
    # q̇ of its response) must give the free model's responses on every shared output, for each command
    # and for a gust zone, and its rigid-mode lift and moment must be m ḧ and I_yy q̇ (the free model's
    # equations of the rigid modes). Only rounding separates them: the bound is 1e-7 of each response's
    # largest value over the frequencies, for systems of condition ~1e6 (the lag spread). The free model
    # is taken before its neutral flight-path mode is settled (a rank-one change of every row that the
    # block, whose rigid motion is an input, does not have: 1e-3 of the c.g. response at 3 rad/s).
    from machgust.pipeline import modal_model_of
    from machgust.timedomain import statespace as S

    sc, tm = sst_scenario, sst_time_model
    model = modal_model_of(sc)
    b, u = sc.reference.b_ref_m, sc.flight.velocity_mps
    monkeypatch.setattr(S, "_settle_flight_path_mode", lambda a, rate: a)
    free = S.assemble_free(model, tm.continuous.table, tm.continuous.aero, b_ref_m=b, velocity_mps=u,
                           controls=sc.controls)
    blk = S.assemble_cosim(model, free.table, free.aero, b_ref_m=b, velocity_mps=u, controls=sc.controls)
    n_z = free.n_zones
    cmds = [n for n, _ in free.extra_inputs]
    assert cmds and blk.b.shape[1] == n_z + 5 + len(cmds)
    names = free.state_names
    i_th, i_hd, i_q = names.index("q_pitch"), names.index("qdot_plunge"), names.index("qdot_pitch")
    shared = [n for n in blk.output_names if n in free.output_names]
    assert {"cg_accel_g", "pivot_bending_Nm", "tail_root_torque_Nm", "delta_elevator_rad",
            "hinge_moment_elevator_Nm", "hinge_moment_aileron_Nm"} <= set(shared)
    omega = np.geomspace(0.2, 150.0, 12)

    def response(ss, col, s):
        x = np.linalg.solve(s * np.eye(ss.a.shape[0]) - ss.a, ss.b[:, col])
        return x, ss.c @ x + ss.d[:, col]

    for col_free, col_blk in [(n_z + j, n_z + 5 + j) for j in range(len(cmds))] + [(n_z // 2, n_z // 2)]:
        got, want, lift, m_hdd = [], [], [], []
        for w in omega:
            s = 1j * w
            x, y = response(free, col_free, s)
            th, hd, q = x[i_th] / b, x[i_hd], x[i_q] / b
            v = np.array([th, hd, q, s * hd, s * q])
            xb = np.linalg.solve(s * np.eye(blk.a.shape[0]) - blk.a, blk.b[:, n_z : n_z + 5] @ v + blk.b[:, col_blk])
            yb = blk.c @ xb + blk.d[:, n_z : n_z + 5] @ v + blk.d[:, col_blk]
            got.append([yb[blk.output_names.index(n)] for n in shared])
            want.append([y[free.output_names.index(n)] for n in shared])
            lift.append(yb[:2])
            m_hdd.append([model.gen_mass[0] * s * hd, model.gen_mass[1] * b**2 * s * q])
        got, want = np.array(got), np.array(want)
        scale = np.abs(want).max(axis=0)
        err = np.abs(got - want).max(axis=0) / np.where(scale > 0, scale, 1.0)  # 0 where the input reaches nothing
        assert np.all(err < 1e-7), dict(zip(shared, err, strict=True))
        lift, m_hdd = np.array(lift), np.array(m_hdd)
        assert np.all(np.abs(lift - m_hdd).max(axis=0) < 1e-7 * np.abs(m_hdd).max(axis=0)), (col_free, lift, m_hdd)


def test_time_model_at_another_step_discretises_the_continuous_model_built_before(seed_scenario):
    from machgust.timedomain.model import build_time_model

    a = build_time_model(seed_scenario, dt_s=0.004)
    b = build_time_model(seed_scenario, dt_s=0.002)
    assert b.continuous is a.continuous and b.dt_s == b.discrete.dt_s == 0.002 and a.discrete.dt_s == 0.004
    assert build_time_model(seed_scenario, dt_s=0.004) is a
    fresh = build_time_model(seed_scenario, dt_s=0.002, reuse=False)  # the same bits, built afresh
    assert fresh.continuous is not a.continuous
    for name in ("a", "b", "c", "d", "zone_delay_samples"):
        assert np.array_equal(getattr(fresh.discrete, name), getattr(b.discrete, name)), name
