"""Control inputs of the time model: the control columns of the rational fit, the actuators, and the
continuous model's response to the commands against the frequency-domain method built directly from the
Mach-box GAFs (modal equations with Q_hδ(k), times the actuator), the static aeroelastic solution, and
the exact (zero-order-hold) discretisation."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.linalg import expm

from machgust.aero.coefficients import aero_from_scenario
from machgust.aero.gaf import default_k, generalized_forces
from machgust.errors import InputError
from machgust.response.plant import Actuators, plant_from_gafs, plant_from_table
from machgust.scenario.loader import parse_scenario
from machgust.structure.modes import scenario_modal_model
from machgust.timedomain.discrete import Stepper
from machgust.timedomain.model import FIT_RMS_TOLERANCE, build_time_model, control_fit_errors
from machgust.timedomain.statespace import assemble_free

ROOT = Path(__file__).resolve().parents[1]

CONTROLS = """
[[controls]]
name = "flap"
component = "wing"
hinge_chord_fraction = 0.75
eta_start = 0.3
eta_end = 0.9
actuator_hz = 8
actuator_damping = 0.6

[[controls]]
name = "elevator"
component = "tail"
hinge_chord_fraction = 0.7
actuator_hz = 12
"""


def _scenario(controls: str = CONTROLS, boxes: int = 24):
    text = (ROOT / "scenarios" / "seed_wing_tail_m25.toml").read_text()
    text = text.replace("chordwise_boxes = 60", f"chordwise_boxes = {boxes}")
    return parse_scenario(text + controls, name="seed_controls", source="seed_controls.toml")


@pytest.fixture(scope="module")
def seed():
    sc = _scenario()
    return sc, build_time_model(sc, dt_s=0.005), scenario_modal_model(sc)


@pytest.fixture(scope="module")
def gaf_plant(seed):
    """The frequency-domain method from the GAFs (no rational fit, no time-model table)."""
    sc, tm, model = seed
    fl, ref = sc.flight, sc.reference
    setup = aero_from_scenario(sc)
    gaf = generalized_forces(setup, model, default_k(float(model.freq_hz.max()), ref.b_ref_m, fl.velocity_mps),
                             q_pa=fl.dynamic_pressure_pa, velocity_mps=fl.velocity_mps, controls=sc.controls,
                             keep_solutions=True)
    return plant_from_gafs(model, gaf, Actuators.of(sc.controls), delay_x_m=ref.x_m)


def _fitted_plant(tm, model, actuators):
    """The frequency-domain method with the realised rational fit in place of the tabulated GAFs: the
    modal equations the state-space model must realise exactly."""
    c = tm.continuous
    fa, tab = c.aero, c.table
    return plant_from_table(model, tab, actuators, b_ref_m=tm.b_ref_m, velocity_mps=c.velocity_mps,
                            q_at=lambda k: fa.table_transfer(tab, k, tm.b_ref_m, c.velocity_mps))


def _response(ss, plant, omega):
    """The state-space responses (per gust at x = 0, per command) in the plant's output order."""
    cols = [ss.output_names.index(n) for n in plant.names]
    return ss.frequency_response(omega)[:, cols], ss.input_response(omega)[:, cols]


def test_the_model_has_the_command_inputs_actuator_states_and_control_outputs(seed):
    sc, tm, _ = seed
    c, dm = tm.continuous, tm.discrete
    assert dm.input_names == ("w_gust_mps", "delta_flap_cmd_rad", "delta_elevator_cmd_rad")
    assert dm.input_units[1:] == ("rad", "rad")
    for name in ("flap", "elevator"):
        for out, unit in ((f"delta_{name}_rad", "rad"), (f"delta_rate_{name}_rad_s", "rad/s"),
                          (f"hinge_moment_{name}_Nm", "N*m")):
            assert c.output_units[c.output_names.index(out)] == unit
        assert f"delta_{name}" in c.state_names and f"deltadot_{name}" in c.state_names
    assert c.is_stable()
    # the actuator poles: s² + 2ζω s + ω² = 0, exactly
    for ctl in sc.controls:
        w, z = ctl.actuator_omega_rad_s, ctl.actuator_damping
        p = -z * w + 1j * w * math.sqrt(1 - z * z)
        assert np.abs(c.poles() - p).min() <= 1e-9 * w


def test_the_control_columns_are_fitted_within_the_time_models_tolerance(seed):
    # The control columns take A0, A1, A2 and the modes' lags; their GAF elements (each relative to its
    # own largest value) are fitted to within 1 %, the fit target of the time model (DEFAULT_LAGS).
    errors = control_fit_errors(seed[1])
    assert [e["name"] for e in errors] == ["flap", "elevator"]
    for e in errors:
        assert e["gaf_max_rel_error"] < 0.01, e
        assert e["load_max_rel_error"] < 0.01, e
        assert e["hinge_max_rel_error"] < 0.01, e


def test_the_state_space_model_realises_the_modal_equations_of_its_fit(seed):
    # The modal equations with the fitted Q(s) (and the actuator) in the frequency domain against the
    # assembled state-space model: the same equations, so round-off only (1e-8 of each output's peak).
    # Without structural damping (the time model's viscous g·ω_h·M_h equals the hysteretic g only at
    # resonance) and with springs on plunge and pitch (the free model settles its neutral flight-path
    # mode, :func:`~machgust.timedomain.statespace._settle_flight_path_mode`): those two approximations are
    # part of the comparison with the GAFs below.
    sc, tm, model = seed
    undamped = replace(model, damping_g=np.zeros_like(model.damping_g), freq_hz=np.r_[0.7, 0.9, model.freq_hz[2:]])
    c = tm.continuous
    ss = assemble_free(undamped, c.table, c.aero, b_ref_m=tm.b_ref_m, velocity_mps=c.velocity_mps,
                       controls=sc.controls)
    plant = _fitted_plant(tm, undamped, Actuators.of(sc.controls))
    omega = np.geomspace(0.05, plant.omega_max, 300)
    hw, hu = plant.responses(omega)
    sw, su = _response(ss, plant, omega)
    for i, name in enumerate(plant.names):
        for got, want in ((sw[:, i], hw[:, i]), *((su[:, i, c], hu[:, i, c]) for c in range(hu.shape[2]))):
            assert_allclose(got, want, rtol=0, atol=1e-8 * np.abs(want).max() + 1e-300, err_msg=name)


def test_command_response_matches_the_frequency_domain_method_from_the_gafs(seed, gaf_plant):
    # Outputs per rad of each command, continuous state-space model against the modal equations with the
    # Mach-box Q_hδ(k) at each k (GAFs of `generalized_forces`, splined in k, no rational fit) times the
    # actuator: their difference, in the L2 norm over the GAF table's band, within the time model's
    # stated tolerance on rms (FIT_RMS_TOLERANCE) of each response's own norm; so is the gust response.
    sc, tm, _ = seed
    omega = np.geomspace(0.05, gaf_plant.omega_max, 1500)
    hw, hu = gaf_plant.responses(omega)
    sw, su = _response(tm.continuous, gaf_plant, omega)
    worst = {}
    for i, name in enumerate(gaf_plant.names):
        pairs = [("gust", sw[:, i], hw[:, i])] + [(c, su[:, i, j], hu[:, i, j])
                                                  for j, c in enumerate(gaf_plant.actuators.names)]
        for what, got, want in pairs:
            norm = np.sqrt(np.trapezoid(np.abs(want) ** 2, omega))
            if norm == 0.0:
                assert np.abs(got).max() <= 1e-12, (name, what)
                continue
            worst[(name, what)] = np.sqrt(np.trapezoid(np.abs(got - want) ** 2, omega)) / norm
    assert max(worst.values()) < FIT_RMS_TOLERANCE, sorted(worst.items(), key=lambda kv: -kv[1])[:5]


def test_the_time_model_table_and_the_gafs_are_the_same_aerodynamics(seed, gaf_plant):
    # The time model's table (gust zones, summed with their delays) and the GAFs with their station
    # loads, both from the Mach box: the same frequency-domain plant to round-off at the tabulated k
    # (between them each splines its own columns).
    sc, tm, model = seed
    c = tm.continuous
    table_plant = plant_from_table(model, c.table, Actuators.of(sc.controls), b_ref_m=tm.b_ref_m,
                                   velocity_mps=c.velocity_mps)
    assert table_plant.names == gaf_plant.names
    omega = c.table.k[1:] * c.velocity_mps / tm.b_ref_m
    for a, b in zip(table_plant.responses(omega), gaf_plant.responses(omega), strict=True):
        scale = np.abs(b).max(axis=0, keepdims=True)
        assert np.all(np.abs(a - b) <= 1e-7 * scale + 1e-300)


def test_steady_command_on_a_supported_model_gives_the_static_aeroelastic_solution(seed):
    # With springs on plunge and pitch (a model on a support) a constant command has a steady state;
    # the model's, −C A⁻¹ B + D, against the static aeroelastic solution of the GAFs at k = 0,
    # (K − Q(0)/b) a = Q_hδ(0) δ, δ = δ_cmd, y = A_m(0) a/b + A_δ(0) δ (no inertia at rest): the fit
    # imposes A0 = Q(0), so they agree to round-off.
    sc, tm, model = seed
    held = replace(model, freq_hz=np.r_[0.7, 0.9, model.freq_hz[2:]])
    tab = tm.continuous.table
    ss = assemble_free(held, tab, tm.continuous.aero, b_ref_m=tm.b_ref_m, velocity_mps=tm.continuous.velocity_mps,
                       controls=sc.controls)
    assert ss.is_stable() and ss.a.shape[0] == tm.continuous.a.shape[0] + 1  # the plunge is a state
    n_z = ss.n_zones
    dc = -ss.c @ np.linalg.solve(ss.a, ss.b[:, n_z:]) + ss.d[:, n_z:]
    n_h = tab.n_modes
    q0 = tab.q[0].real
    stiff = np.diag(held.gen_mass * held.omega_rad_s**2)
    a = np.linalg.solve(stiff - q0[:n_h, :n_h] / tm.b_ref_m, q0[:n_h, tab.control_columns])
    rows = q0[n_h:, :n_h] @ a / tm.b_ref_m + q0[n_h:, tab.control_columns]  # loads, then hinge moments
    names = [*tab.load_names, *(f"hinge_moment_{c}_Nm" for c in tab.controls)]
    for i, name in enumerate(names):
        got = dc[ss.output_names.index(name)]
        assert_allclose(got, rows[i], rtol=1e-9, atol=1e-9 * np.abs(rows).max(), err_msg=name)
    for j, c in enumerate(tab.controls):
        assert_allclose(dc[ss.output_names.index(f"delta_{c}_rad")], np.eye(len(tab.controls))[j], atol=1e-12)
        assert_allclose(dc[ss.output_names.index(f"delta_rate_{c}_rad_s")], 0.0, atol=1e-12)
    for i, m in enumerate(held.names):
        assert_allclose(dc[ss.output_names.index(f"q_{m}_m")], a[i], rtol=1e-9, atol=1e-9 * np.abs(a).max())


def test_the_discrete_model_holds_the_command_exactly(seed):
    # A step of one command, zero-order hold: the discrete model's samples equal the continuous
    # model's exact solution x(t) = ∫₀ᵗ e^{Aσ}dσ B u at every sample time (1e-9 of the peak).
    _, tm, _ = seed
    c, dm = tm.continuous, tm.discrete
    n, n_z = 400, c.n_zones
    u = np.zeros((n, dm.n_other))
    u[:, 0] = 0.01
    y = Stepper(dm).run(np.zeros(n), u)
    aug = np.zeros((c.a.shape[0] + 1, c.a.shape[0] + 1))
    aug[:-1, :-1], aug[:-1, -1] = c.a, c.b[:, n_z] * 0.01
    step = expm(aug * dm.dt_s)
    z = np.zeros(c.a.shape[0] + 1)
    z[-1] = 1.0
    want = np.empty_like(y)
    for i in range(n):
        want[i] = c.c @ z[:-1] + c.d[:, n_z] * 0.01
        z = step @ z
    for i, name in enumerate(dm.output_names):
        assert_allclose(y[:, i], want[:, i], rtol=0, atol=1e-9 * np.abs(want[:, i]).max() + 1e-300, err_msg=name)


def test_controls_leave_the_modes_and_zones_of_the_fit_as_they_were(seed):
    # The same scenario without [[controls]]: its model is the with-controls model's modes, zones and
    # loads (the table's shared columns differ by round-off of the larger Mach-box solve only).
    sc, tm, _ = seed
    plain = build_time_model(_scenario(controls=""), dt_s=0.005).continuous
    c = tm.continuous
    keep = [c.state_names.index(n) for n in plain.state_names]
    outs = [c.output_names.index(n) for n in plain.output_names]
    assert_allclose(c.a[np.ix_(keep, keep)], plain.a, rtol=0, atol=1e-7 * np.abs(plain.a).max())
    assert_allclose(c.b[keep, : plain.n_zones], plain.b, rtol=0, atol=1e-7 * np.abs(plain.b).max())
    got = c.c[np.ix_(outs, keep)]
    assert np.all(np.abs(got - plain.c) <= 1e-7 * np.abs(plain.c).max(axis=1, keepdims=True))


def test_controls_need_the_entering_zone_split():
    sc = _scenario()
    with pytest.raises(InputError, match=r"^--zone-split: 'receiving' is not available with \[\[controls\]\]"):
        build_time_model(sc, dt_s=0.005, zone_split="receiving")


# ---------------------------------------------------------------- simulate --control-csv


def _scenario_file(tmp_path) -> Path:
    text = (ROOT / "scenarios" / "seed_wing_tail_m25.toml").read_text().replace("chordwise_boxes = 60",
                                                                               "chordwise_boxes = 24")
    path = tmp_path / "seed_controls.toml"
    path.write_text(text + CONTROLS, encoding="utf-8")
    return path


def test_simulate_control_csv_step_equals_the_continuous_step_response(seed, tmp_path, capsys):
    # A step of the flap command (0.01 rad from t = 0) through `machgust simulate --control-csv`, no gust:
    # every output against python-control's forced_response of the continuous model (exact for an input
    # constant between the samples), 1e-9 of each output's peak.
    import json

    import control

    from machgust.cli.main import main

    _, tm, _ = seed
    n, dt = 600, 0.005
    t = np.arange(n) * dt
    csv = tmp_path / "cmd.csv"
    csv.write_text("t_s,delta_flap_cmd_rad\n" + "".join(f"{float(v)!r},0.01\n" for v in t), encoding="utf-8")
    out = tmp_path / "out.csv"
    assert main(["simulate", str(_scenario_file(tmp_path)), "--control-csv", str(csv), "--output-csv", str(out),
                 "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["samples"] == n and r["dt_reason"] == "the step of --control-csv"
    assert r["commands"] == {"delta_flap_cmd_rad": {"unit": "rad", "peak": 0.01},
                             "delta_elevator_cmd_rad": {"unit": "rad", "peak": 0.0}}
    header = out.read_text().splitlines()[0].split(",")
    rec = np.loadtxt(out, delimiter=",", skiprows=1)
    assert_allclose(rec[:, header.index("w_gust_mps")], 0.0, atol=0)
    c = tm.continuous
    sys = c.to_control()
    u = np.zeros((sys.ninputs, n))
    u[sys.input_labels.index("delta_flap_cmd_rad")] = 0.01
    y = control.forced_response(sys, T=t, U=u).outputs
    for name in header[2:]:
        want = y[c.output_names.index(name)]
        got = rec[:, header.index(name)]
        assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max() + 1e-300, err_msg=name)
    assert r["outputs"]["delta_flap_rad"]["peak"] == pytest.approx(np.abs(want := y[c.output_names.index(
        "delta_flap_rad")]).max(), rel=1e-9) and want[-1] == pytest.approx(0.01, rel=1e-3)


def test_control_and_gust_csv_together_add_up(seed, tmp_path, capsys):
    # Both files on the same times: the response is the sum of the two runs (linearity), bit-compatible
    # up to round-off; a gust file on other times is refused.
    import json

    from machgust import pipeline

    sc, tm, _ = seed
    n, dt = 300, 0.005
    t = np.arange(n) * dt
    rng = np.random.default_rng(7)
    w, d = rng.standard_normal(n), 0.01 * rng.standard_normal(n)
    gust = tmp_path / "gust.csv"
    gust.write_text("t_s,w_mps\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, w, strict=True)))
    cmd = tmp_path / "cmd.csv"
    cmd.write_text("t_s,delta_elevator_cmd_rad\n"
                   + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, d, strict=True)))
    both = pipeline.control_history(sc, cmd, gust_csv=gust, model=tm)
    alone = pipeline.control_history(sc, cmd, model=tm)
    gust_only = pipeline.gust_history(sc, gust, model=tm)
    assert both.kind == "control-csv" and np.array_equal(both.record.w, w)
    scale = np.abs(both.record.y).max(axis=0) + 1e-300
    assert np.all(np.abs(both.record.y - alone.record.y - gust_only.record.y) <= 1e-10 * scale)
    other = tmp_path / "other.csv"
    other.write_text("t_s,w_mps\n" + "".join(f"{float(a)!r},0\n" for a in t[:-1]))
    with pytest.raises(InputError, match=r"^--gust-csv: its times \(299 rows"):
        pipeline.control_history(sc, cmd, gust_csv=other, model=tm)
    json.dumps(both.summary)


@pytest.mark.parametrize(("text", "match"), [
    ("t_s,delta_aileron_cmd_rad\n0,0\n0.005,0\n", r"cmd.csv:1: column 'delta_aileron_cmd_rad' is not one of "
                                                   r"delta_flap_cmd_rad, delta_elevator_cmd_rad"),
    ("t_s\n0\n0.005\n", r"cmd.csv:1: columns \['t_s'\] must be t_s, then some of"),
    ("t_s,delta_flap_cmd_rad,delta_flap_cmd_rad\n0,0,0\n0.005,0,0\n", r"cmd.csv:1: columns .* name a command twice"),
    ("t_s,delta_flap_cmd_rad\n0,0\n0.005,x\n", r"cmd.csv:3: '0.005,x' is not two numbers"),
])
def test_bad_command_csv_is_a_one_line_error(seed, tmp_path, text, match):
    from machgust import pipeline

    sc, tm, _ = seed
    path = tmp_path / "cmd.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=match) as info:
        pipeline.control_history(sc, path, model=tm)
    assert "\n" not in str(info.value)


def test_control_csv_log_replays_bit_for_bit(seed, tmp_path):
    from machgust import pipeline

    sc, tm, _ = seed
    t = np.arange(200) * 0.005
    cmd = tmp_path / "cmd.csv"
    cmd.write_text("t_s,delta_flap_cmd_rad\n" + "".join(f"{float(a)!r},{0.01 * math.sin(9 * a)!r}\n" for a in t))
    run = pipeline.control_history(sc, cmd, model=tm, log_path=tmp_path / "run.mcap")
    rep = pipeline.replay(tmp_path / "run.mcap")
    assert rep.identical, rep.summary
    assert run.summary["log"] == str(tmp_path / "run.mcap")


# ---------------------------------------------------------------- FMU command inputs


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_with_command_inputs_equals_simulate_control_csv(seed, tmp_path, version):
    # The FMU exported from a scenario with [[controls]] takes the commands as inputs: driven by a gust and
    # both commands it gives `simulate --control-csv --gust-csv` on the same samples, bit for bit with the
    # compiled backend (the same arithmetic in the same order), else within 1e-9 of each output's peak.
    from fmpy.validation import validate_fmu

    from machgust import pipeline
    from machgust.timedomain import _native
    from test_fmu import drive_inputs

    sc, tm, _ = seed
    fmu = pipeline.export_fmu(sc, tmp_path / f"c{version}.fmu", fmi_version=version, dt_s=tm.dt_s, model=tm)
    assert validate_fmu(str(fmu.path)) == []
    n = 400
    t = np.arange(n) * tm.dt_s
    rng = np.random.default_rng(3)
    w = np.sin(4.0 * t) + 0.2 * rng.standard_normal(n)
    flap, elev = 0.01 * np.sin(9.0 * t), 0.005 * (t > 0.5)
    (tmp_path / "gust.csv").write_text("t_s,w_mps\n" + "".join(f"{float(a)!r},{float(b)!r}\n"
                                                               for a, b in zip(t, w, strict=True)))
    (tmp_path / "cmd.csv").write_text("t_s,delta_flap_cmd_rad,delta_elevator_cmd_rad\n" + "".join(
        f"{float(a)!r},{float(b)!r},{float(c)!r}\n" for a, b, c in zip(t, flap, elev, strict=True)))
    run = pipeline.control_history(sc, tmp_path / "cmd.csv", gust_csv=tmp_path / "gust.csv", model=tm)
    got = drive_inputs(fmu.path, {"w_gust_mps": w, "delta_flap_cmd_rad": flap, "delta_elevator_cmd_rad": elev},
                       tm.dt_s)
    want = run.record.y
    if _native.backend() == "c":
        assert np.array_equal(got, want)
    else:
        peak = np.abs(want).max(axis=0)
        assert np.all(np.abs(got - want) <= 1e-9 * np.where(peak > 0, peak, 1.0))


def test_turbulence_without_a_law_leaves_the_deflections_at_zero(seed):
    # A turbulence run of a model with controls and no law: the commands are held at 0, so are δ and δ̇
    # (record, stationary rms and interval all exactly 0), and the gust outputs are as without controls.
    from machgust.timedomain.simulation import simulate_turbulence_record

    sc, tm, _ = seed
    run = simulate_turbulence_record(tm, sc, duration_s=20.0, seed=2)
    for name in ("delta_flap_rad", "delta_rate_flap_rad_s", "delta_elevator_rad", "delta_rate_elevator_rad_s"):
        o = run.summary["outputs"][name]
        assert o["rms_time"] == 0.0 and o["rms_psd"] == 0.0 and o["ci95"] == [0.0, 0.0] and o["within"]
        assert o["ratio"] is None and o["beyond_gaf_fraction"] == 0.0
    assert run.summary["outputs"]["hinge_moment_flap_Nm"]["rms_time"] > 0
