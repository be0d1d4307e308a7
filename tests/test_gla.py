"""Gust-load alleviation: balanced truncation, loop margins and closed loops against exact references, and
the SST's law against its goals — stable, margins at each command, the objective's rms down, deflections and
rates inside their limits — with a long closed-loop record against the closed-loop PSD."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from machgust.errors import InputError
from machgust.gla.controller import Controller, read_controller
from machgust.gla.loop import close_loop, closed_loop_state_space, loop_margins, return_ratios, screen_margins
from machgust.gla.reduce import balanced_truncation
from machgust.scenario.loader import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SST = ROOT / "scenarios" / "sst_m27.toml"


def _random_stable(rng, n, m, p):
    a = rng.standard_normal((n, n))
    a -= (np.abs(np.linalg.eigvals(a).real).max() + 0.5) * np.eye(n)
    return a, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


def _frf(a, b, c, d, w):
    eye = np.eye(a.shape[0])
    return np.stack([c @ np.linalg.solve(1j * x * eye - a, b) + d for x in w])


def test_balanced_truncation_keeps_the_hankel_error_bound():
    # Glover's bound: ‖G − G_r‖∞ ≤ 2 Σ_{i>r} σ_i; the full order reproduces G (round-off), and the
    # Hankel singular values are those of √(eig(P Q)).
    rng = np.random.default_rng(11)
    a, b, c, d = _random_stable(rng, 12, 2, 3)
    w = np.geomspace(1e-3, 1e3, 4000)
    g = _frf(a, b, c, d, w)
    full = balanced_truncation(a, b, c, d, 12)
    assert_allclose(_frf(full.a, full.b, full.c, full.d, w), g, rtol=0, atol=1e-9 * np.abs(g).max())
    from scipy.linalg import solve_continuous_lyapunov

    p = solve_continuous_lyapunov(a, -b @ b.T)
    q = solve_continuous_lyapunov(a.T, -c.T @ c)
    ref = np.sort(np.sqrt(np.abs(np.linalg.eigvals(p @ q))))[::-1]  # eig(PQ) resolves them to ~ε·σ_1 only
    assert_allclose(full.hsv, ref, rtol=1e-8, atol=1e-8 * ref[0])
    for r in (2, 5, 8):
        red = balanced_truncation(a, b, c, d, r)
        err = max(np.linalg.norm(gi - hi, 2) for gi, hi in zip(g, _frf(red.a, red.b, red.c, red.d, w), strict=True))
        assert err <= red.error_bound * (1 + 1e-9)
        assert red.error_bound == pytest.approx(2 * full.hsv[r:].sum())


def test_loop_margins_of_a_third_order_loop_are_the_analytic_ones():
    # L(s) = 30/((s+1)(s+2)(s+3)): phase crossover at ω = √11 with |L| = 30/60 (gain margin 20 log10 2 dB);
    # gain crossover where |L| = 1, phase margin 180° + ∠L there (solved here with brentq).
    from scipy.optimize import brentq

    w = np.geomspace(1e-2, 1e2, 20000)
    s = 1j * w
    plant = (1.0 / ((s + 1) * (s + 2) * (s + 3)))[:, None, None]
    k = np.full((w.size, 1, 1), -30.0 + 0j)  # u = −30 y: the loop −K P = 30 P
    wc = brentq(lambda x: abs(30.0 / ((1j * x + 1) * (1j * x + 2) * (1j * x + 3))) - 1.0, 0.1, 10.0)
    pm = 180.0 + math.degrees(np.angle(30.0 / ((1j * wc + 1) * (1j * wc + 2) * (1j * wc + 3))))
    (m,) = loop_margins(plant, k, [0], w)
    assert m.gain_db == pytest.approx(20 * math.log10(2.0), abs=1e-3)
    assert m.gain_hz == pytest.approx(math.sqrt(11) / (2 * math.pi), rel=1e-4)
    assert m.phase_deg == pytest.approx(pm, abs=1e-3) and m.phase_hz == pytest.approx(wc / (2 * math.pi), rel=1e-4)
    g, p = screen_margins(return_ratios(plant, k, [0]))
    assert g[0] == pytest.approx(20 * math.log10(2.0), abs=1e-2) and p[0] == pytest.approx(pm, abs=1e-2)


@pytest.fixture(scope="module")
def sst():
    from machgust.pipeline.stages import time_model

    sc = load_scenario(SST)
    return sc, time_model(sc)


@pytest.fixture(scope="module")
def law(sst, tmp_path_factory):
    from machgust.pipeline.gla import gla

    sc, tm = sst
    path = tmp_path_factory.mktemp("gla") / "sst_law.json"
    return gla(sc, model=tm, out=path)


def test_the_sst_law_meets_its_goals(law):
    # Closed loop stable; gain margin ≥ 6 dB and phase margin ≥ 45° at each command (loop broken there, the
    # other closed) on the GAF plant and on the state-space model; pivot bending rms 15 % or more lower
    # (frequency domain from the GAF table, and on the state-space model's whole band); 3 rms of each
    # deflection and rate at σ_w = 1 m/s inside the control's limits.
    s = law.summary()
    assert s["controls"] == ["elevator", "aileron"] and s["sensors"] == ["cg_accel_g", "pilot_accel_g"]
    assert s["closed_loop_poles"]["stable"] and s["closed_loop_poles"]["max_real_1_per_s"] < 0
    for m in s["margins"]:
        for where in ("gaf_plant", "state_space"):
            g, p = m[where]["gain_db"], m[where]["phase_deg"]
            assert g is None or g >= 6.0, (m["control"], where, g)
            assert p is None or p >= 45.0, (m["control"], where, p)
    assert s["objective_ratio"] <= 0.85
    bend = s["outputs"]["pivot_bending_Nm"]
    assert bend["rms_closed_state_space"] <= 0.85 * bend["rms_open_state_space"]
    for lim in s["limits"]:
        assert 0 < lim["deflection_limit_use"] <= 1.0 and 0 < lim["rate_limit_use"] <= 1.0
    json.dumps(s)
    assert law.controller.order <= 12


def test_the_closed_loop_state_space_model_is_the_loop_algebra(sst, law):
    # The assembled continuous closed loop (plant + law states) against u = K S y solved per frequency on
    # the plant's responses: the same loop, round-off only.
    from machgust.gla.loop import state_space_responses

    sc, tm = sst
    ctl = law.controller
    w = np.geomspace(0.05, 300.0, 400)
    pw, pu = state_space_responses(tm.continuous, w)
    sens = [tm.continuous.output_names.index(n) for n in ctl.sensors]
    y, u = close_loop(pw, pu, ctl.frequency_response(w), sens)
    cl = closed_loop_state_space(tm.continuous, ctl)
    h = cl.frequency_response(w)
    n_y = len(tm.continuous.output_names)
    scale = np.abs(y).max(axis=0)
    assert np.all(np.abs(h[:, :n_y] - y) <= 1e-8 * scale + 1e-300)
    assert np.all(np.abs(h[:, n_y:] - u) <= 1e-8 * np.abs(u).max(axis=0))


def test_the_state_space_closed_loop_agrees_with_the_gaf_closed_loop_in_the_table_band(sst, law):
    # Within the GAF table's band, the closed loop of the continuous state-space model (rational fit)
    # against the closed loop of the frequency-domain method from the GAF table: every output's rms within
    # the time model's stated rms tolerance (FIT_RMS_TOLERANCE, 2 %).
    from machgust.gla.loop import rms_under, state_space_responses
    from machgust.pipeline.gla import _plants
    from machgust.timedomain.model import FIT_RMS_TOLERANCE

    sc, tm = sst
    ctl = law.controller
    pl = _plants(sc, tm, 1.0)
    w = pl.omega_fd
    sw, su = state_space_responses(tm.continuous, w)
    cols = [tm.continuous.output_names.index(n) for n in pl.fd.names]
    k = ctl.frequency_response(w)
    sens = [pl.fd.names.index(s) for s in ctl.sensors]
    yf, _ = close_loop(pl.fd_w, pl.fd_u, k, sens)
    ys, _ = close_loop(sw[:, cols], su[:, cols], k, sens)
    rf, rs = rms_under(yf, w, pl.phi_fd), rms_under(ys, w, pl.phi_fd)
    assert np.all(np.abs(rs / rf - 1.0) < FIT_RMS_TOLERANCE), dict(zip(pl.fd.names, rs / rf - 1.0, strict=True))


@pytest.mark.slow
def test_a_1200_s_closed_loop_record_agrees_with_the_closed_loop_psd(sst, law):
    # 1200 s of turbulence with the law in the loop, sampled at the model's step. The closed-loop PSD of
    # that sampled loop (exact stationary rms for this filter and step): the objective's and the commands'
    # record rms inside their 95 % intervals, every output inside the family's joint 95 % interval
    # (Bonferroni, z for 0.05/n each). The continuous closed loop (continuous law, exact spectrum) is within
    # 2 % of the sampled one: the step's own 1 % (DT_RMS_TOLERANCE) and the law's sample-and-hold (about
    # 1.5 steps of delay). Against the closed loop of the frequency-domain method from the GAF table (no
    # fitted model), every output inside the same family interval widened by the fit's rms tolerance
    # (measured: record / GAF closed loop 0.995 .. 1.023; the tail-root loads, off open loop by what the fit
    # adds beyond the table, are within 2 % with the law, whose elevator dominates them).
    from scipy.stats import norm

    from machgust.pipeline.gla import simulate_controller
    from machgust.timedomain.model import FIT_RMS_TOLERANCE

    sc, tm = sst
    run = simulate_controller(sc, law.path, duration_s=1200.0, seed=5, model=tm)
    outs = {n: o for n, o in run.summary["outputs"].items() if not n.startswith("q_")}
    z95 = 1.959963984540054
    z_family = float(norm.ppf(1 - 0.025 / len(outs)))
    for n, o in outs.items():
        eps = (o["ci95"][1] / o["rms_psd"] - 1.0) / z95  # ε = 1/(2√(B_e T)) of this output
        lo, hi = o["rms_psd"] * (1 - z_family * eps), o["rms_psd"] * (1 + z_family * eps)
        assert lo <= o["rms_time"] <= hi, (n, o)
        assert abs(o["rms_psd"] / o["rms_psd_exact"] - 1.0) < 0.02, (n, o)
        fd = o["rms_frequency_domain"]
        lo = fd * (1 - z_family * eps) * (1 - FIT_RMS_TOLERANCE)
        hi = fd * (1 + z_family * eps) * (1 + FIT_RMS_TOLERANCE)
        assert lo <= o["rms_time"] <= hi, (n, o)
    for n in ("pivot_bending_Nm", "delta_elevator_cmd_rad", "delta_aileron_cmd_rad"):
        assert outs[n]["within"], (n, outs[n])
    assert run.summary["controller"]["plant_matches"]
    assert outs["pivot_bending_Nm"]["rms_time"] < 0.85 * law.summary()["outputs"]["pivot_bending_Nm"][
        "rms_open_state_space"]


def test_controller_file_round_trip_and_bad_files(law, tmp_path):
    ctl, ref = read_controller(law.path), law.controller
    for name in ("a", "b", "c", "ad", "bd"):
        assert np.array_equal(getattr(ctl, name), getattr(ref, name)), name  # JSON keeps every bit
    assert (ctl.sensors, ctl.commands, ctl.dt_s) == (ref.sensors, ref.commands, ref.dt_s)
    assert ctl.meta["design"]["objective"] == "pivot_bending_Nm"
    obj = json.loads(law.path.read_text())
    assert obj["format"] == "machgust-controller" and obj["dt_s"] == law.model.dt_s
    bad = tmp_path / "bad.json"
    obj["discrete"]["a"] = "x"
    bad.write_text(json.dumps(obj))
    with pytest.raises(InputError, match=r"^--controller: .*'discrete.a' is missing or not a matrix"):
        read_controller(bad)
    bad.write_text("{}")
    with pytest.raises(InputError, match=r"^--controller: .*'format' must be 'machgust-controller'"):
        read_controller(bad)
    with pytest.raises(InputError, match=r"^controller.b: shape"):
        Controller(np.eye(2), np.zeros((2, 3)), np.zeros((1, 2)), ("a", "b"), ("c",), 0.01, np.eye(2), np.zeros((2, 3)))


def test_gla_cli_json_and_one_line_errors(sst, tmp_path, capsys):
    from machgust.cli.main import main

    assert main(["gla", str(SST), "--control", "flap"]) == 2
    err = capsys.readouterr().err
    assert "--control: 'flap' is not one of elevator, aileron" in err and err.count("\n") == 1
    assert main(["gla", str(SST), "--sensors", "cg_accel_g,nose_g"]) == 2
    assert "--sensors: 'nose_g' is not one of" in capsys.readouterr().err
    assert main(["gla", str(SST), "--objective", "delta_aileron_rad"]) == 2
    assert "--objective: 'delta_aileron_rad' is not one of" in capsys.readouterr().err
    seed = ROOT / "scenarios" / "seed_wing_tail_m25.toml"
    assert main(["gla", str(seed)]) == 2
    assert "no [[controls]]" in capsys.readouterr().err


def test_gla_cli_prints_one_json_object(tmp_path, capsys):
    from machgust.cli.main import main

    out = tmp_path / "law.json"
    assert main(["gla", str(SST), "--control", "aileron", "--out", str(out), "--plots", str(tmp_path / "p"),
                 "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["controls"] == ["aileron"] and r["controller"]["file"] == str(out)
    assert sorted(Path(p).name for p in r["plots"]) == ["gla_loops.csv", "gla_loops.png", "gla_psd.csv",
                                                        "gla_psd.png"]
    assert all(Path(p).stat().st_size > 0 for p in r["plots"])
    assert r["objective_ratio"] < 1.0 and read_controller(out).c[0].any() == False  # noqa: E712 (elevator row 0)


def test_simulate_with_a_controller_refuses_other_inputs(law, capsys):
    from machgust.cli.main import main

    assert main(["simulate", str(SST), "--controller", str(law.path), "--gust-csv", "x.csv"]) == 2
    assert "--controller: runs turbulence" in capsys.readouterr().err


def test_the_reduced_order_stops_at_a_gap_in_the_hankel_singular_values():
    from machgust.gla.reduce import separated_order

    hsv = np.array([10.0, 9.0, 1.0, 0.051, 0.050, 0.049, 1e-4])
    # the bound 2 Σ tail ≤ 1 % of σ_1 first holds at r = 3, but 1.0 ≥ 2 × 0.051 keeps it there
    assert separated_order(hsv, 0.05) == 3
    # at 1 %, r = 3 leaves 2 × 0.15 = 0.30 > 0.1; r = 4 and 5 cut between nearly equal values; r = 6 does not
    assert separated_order(hsv, 0.01) == 6


def test_the_gla_figures_carry_the_reported_rms_and_margins(law, tmp_path):
    # gla_psd.csv: each curve integrated over frequency gives the open- and closed-loop rms the design reports
    # (the same GAF-plant data; 10-digit CSV). gla_loops.csv: the grid interval (2000 points over 4 decades,
    # 0.2 % in frequency) holding the reported phase-margin frequency brackets 0 dB, and the phase there is
    # 180° − PM away from −180° to within the interval's own change (a loop can be steep at crossover).
    from machgust.plots.gla import write_gla_figures

    files = write_gla_figures(law, tmp_path)
    assert {p.name for p in files} == {"gla_psd.png", "gla_psd.csv", "gla_loops.png", "gla_loops.csv"}
    fd = law.design.evaluation["frequency_domain"]
    data = np.genfromtxt(tmp_path / "gla_psd.csv", delimiter=",", names=True)
    for n in ("pivot_bending_Nm", "cg_accel_g", "pilot_accel_g"):
        for kind in ("open", "closed"):
            rms = math.sqrt(np.trapezoid(data[f"{n}_{kind}"], data["f_hz"]))
            assert rms == pytest.approx(fd[f"{kind}_rms"][n], rel=1e-6), (n, kind)
    loops = np.genfromtxt(tmp_path / "gla_loops.csv", delimiter=",", names=True)
    for m in law.design.evaluation["margins"]:
        g = m["gaf_plant"]
        if g["phase_hz"] is None:
            continue
        name = m["control"]
        i = int(np.searchsorted(loops["f_hz"], g["phase_hz"])) - 1
        gains = loops[f"{name}_gain_db"][i : i + 2]
        assert gains.min() - 0.05 <= 0.0 <= gains.max() + 0.05, (name, gains)
        phases = np.unwrap(loops[f"{name}_phase_deg"], period=360.0)[i : i + 2]
        wrapped = np.abs((phases + 180.0) % 360.0 - 180.0)  # |phase| in [0°, 180°] at each end
        assert wrapped.min() - 0.5 <= 180.0 - g["phase_deg"] <= wrapped.max() + 0.5, (name, phases, g)


def test_cosim_with_the_law_in_the_loop_is_the_linear_closed_loop(sst, law, tmp_path):
    # `cosim --controller`: JSBSim's rigid airplane with the block and the law sampled at its step, against
    # the linear closed loop (the free model and the same law, `simulate --controller`'s loop) on the same
    # gust record. Bar: rms within 10 % (the issue's) on the objective, the sensors and the commands; the
    # open-loop comparison of test_cosim measures 2 %. The law must still lower the objective in the loop.
    from machgust.gla.loop import closed_loop_discrete
    from machgust.integrations.jsbsim.cosim import cosim
    from machgust.integrations.jsbsim.log import replay_cosim, write_cosim_log
    from machgust.pipeline.gla import _at_step
    from machgust.timedomain.discrete import Stepper

    sc, tm = sst
    ctl = law.controller
    r = cosim(sc, "generated", duration_s=120.0, dt_s=ctl.dt_s, seed=3, elastic=True, controller=ctl)
    assert r.names[-len(ctl.commands):] == tuple(f"law_{c}" for c in ctl.commands)
    dm = closed_loop_discrete(_at_step(tm, ctl.dt_s, "the law's").discrete, ctl)
    ys = Stepper(dm).run(r.w_mps)
    skip = int(20.0 / ctl.dt_s)
    open_r = cosim(sc, "generated", duration_s=120.0, dt_s=ctl.dt_s, seed=3, elastic=True)
    for name in ("pivot_bending_Nm", "cg_accel_g", "pilot_accel_g", *ctl.commands):
        got = r.y[skip:, r.names.index(f"law_{name}" if name in ctl.commands else name)].std()
        want = ys[skip:, dm.output_names.index(name)].std()
        assert abs(got / want - 1.0) < 0.10, (name, got / want - 1.0)
    i = r.names.index("pivot_bending_Nm")
    assert r.y[skip:, i].std() < 0.9 * open_r.y[skip:, open_r.names.index("pivot_bending_Nm")].std()

    # Its log keeps the law and replays bit for bit.
    short = cosim(sc, "generated", duration_s=0.5, dt_s=ctl.dt_s, seed=3, elastic=True, controller=ctl)
    path = write_cosim_log(tmp_path / "gla.mcap", sc, short, seed=3, discrete_gust_h_ft=None, duration_s=0.5,
                           controller=ctl)
    rep = replay_cosim(path)
    assert rep["identical"] and rep["model_identical"] and rep["problem"] is None, rep


def test_fmu_with_the_law_inside_equals_the_closed_loop_stepper(sst, law, tmp_path):
    # `export-fmu --controller`: the FMU carries the sampled closed loop (its command inputs kept, added to
    # the law's). Driven by a gust and an elevator command, it equals the closed-loop model's Stepper on the
    # same inputs (1e-9 of each output's peak; the same bits as the compiled stepper, whose arithmetic the
    # FMU's core.c repeats).
    from fmpy import read_model_description

    from machgust.gla.loop import closed_loop_discrete
    from machgust.pipeline import export_fmu
    from machgust.pipeline.gla import _at_step
    from machgust.timedomain import _native
    from machgust.timedomain._native import compiled_stepper
    from machgust.timedomain.discrete import Stepper
    from test_fmu import drive_inputs, gust_record

    sc, tm = sst
    ctl = law.controller
    t2 = _at_step(tm, ctl.dt_s, "the law's")
    res = export_fmu(sc, tmp_path / "gla.fmu", model=t2, controller=law.path)
    assert res.dt_s == ctl.dt_s
    dm = closed_loop_discrete(t2.discrete, ctl, external_commands=True)
    md = read_model_description(str(res.path))
    names = {v.name: v.causality for v in md.modelVariables}
    assert names["delta_elevator_cmd_rad"] == "input" and names["law_delta_elevator_cmd_rad"] == "output"
    n = 600
    w = 1.5 * gust_record(n)
    cmd = np.where(np.arange(n) > 200, 0.002, 0.0)
    st = compiled_stepper(dm) or Stepper(dm)  # the compiled step: the FMU's arithmetic
    want = np.array([st.step([w[k], cmd[k], 0.0]) for k in range(n)])
    got = drive_inputs(res.path, {"w_gust_mps": w, "delta_elevator_cmd_rad": cmd}, ctl.dt_s)
    peak = np.abs(want).max(axis=0)
    assert np.all(np.abs(got - want).max(axis=0) <= 1e-9 * np.where(peak > 0, peak, 1.0))
    if _native.backend() == "c":
        assert np.array_equal(got, want)


def test_bench_times_the_design_and_the_closed_loop_against_forced_response(sst, law):
    # `machgust bench`'s gla section runs on the sampled closed loop (every input fed) and reports
    # positive times, printed on one line of the human output.
    from machgust.bench.core import bench_gla
    from machgust.cli.commands import human_bench

    r = bench_gla(sst[0], hours=0.002, repeats=1, report=law)
    assert r["states"] == law.model.discrete.n_states + law.controller.order and r["dt_s"] == law.controller.dt_s
    for key in ("design_s", "batch_s", "forced_response_s", "speedup_vs_forced_response"):
        assert r[key] > 0 and math.isfinite(r[key]), (key, r[key])
    minimal = {"machbox": {"scenario": "x", "mach": 2.0, "densities": [], "cost_exponent": 0.5,
                           "goal_run": {"boxes": 1, "n_k": 1, "seconds": 1.0}},
               "gaf": {"modes": 1, "n_k": 1, "boxes": 1, "gaf_s": 1.0, "machbox_s": 1.0, "overhead": 0.0}, "gla": r}
    assert "gust-load alleviation: design" in human_bench(minimal)
