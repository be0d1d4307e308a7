"""The time-domain model against the frequency-domain method on the shipped scenarios: the discrete
model against the continuous one (at the default step), both against `machgust psd`, and the rms
check every `simulate` run reports.

Nothing here is compared with frozen numbers: each check compares two methods on whatever grid the
scenario asks for.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import SEED
from machgust.cli.main import main
from machgust.gust.turbulence import discretize_filter, turbulence_filter
from machgust.timedomain.model import FIT_RMS_TOLERANCE, build_time_model
from machgust.timedomain.timeseries import joint_system, stationary_rms


@pytest.fixture(scope="module", params=["seed", "sst"])
def which(request):
    """The shipped scenario a module-wide case is about: "seed" or "sst"."""
    return request.param


@pytest.fixture(scope="module")
def case(which, request):
    """The scenario, its time model at the step it chooses itself, and its von Kármán filter."""
    sc = request.getfixturevalue(f"{which}_scenario")
    tm = build_time_model(sc, dt_s=None)
    turb = tm.turbulence
    filt = turbulence_filter("von_karman", turb.sigma_w_mps, turb.scale_m, sc.flight.velocity_mps)
    return sc, tm, filt


def _continuous_rms_by_solve(ss, filt) -> np.ndarray:
    """The continuous model's rms under the filter, by solving (iωI − A) at each frequency (not the
    eigen-decomposition the step choice uses), trapezoid on its own geometric grid."""
    omega = np.geomspace(1e-4, 1e3 * np.abs(ss.poles()).max(), 12_000)
    g = np.abs(ss.frequency_response(omega)) ** 2 * filt.psd(omega)[:, None]
    return np.sqrt(np.trapezoid(g, omega, axis=0))


def test_discrete_stationary_rms_within_1pct_of_the_continuous_model_at_the_default_step(case, request):
    # Exact discrete stationary rms (filter + delay line + model, discrete Lyapunov) against the
    # continuous model driven by the continuous filter, on every load and acceleration.
    sc, tm, filt = case
    ss, dm = tm.continuous, tm.discrete
    cont = _continuous_rms_by_solve(ss, filt)
    disc = stationary_rms(joint_system(dm, discretize_filter(filt, dm.dt_s)))
    for i, name in enumerate(ss.output_names):
        if name.startswith("q_"):
            continue
        assert disc[i] == pytest.approx(cont[i], rel=0.01), (sc.name, name, dm.dt_s)


def test_default_step_reason_is_reported(case):
    _, tm, _ = case
    assert tm.dt_reason.startswith("the largest of") or tm.dt_reason.startswith("no candidate"), tm.dt_reason


def test_simulate_reports_the_frequency_domain_rms(tmp_path, capsys, seed_psd):
    # rms_frequency_domain is exactly psd's rms of the same scenario; the interval is the record's
    # 95 % interval around it, widened by the fit's stated tolerance.
    assert main(["simulate", str(SEED), "--duration-s", "20", "--seed", "3", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["dt_s"] > 0 and isinstance(r["dt_reason"], str) and r["dt_reason"]
    psd = seed_psd
    for name, rms in zip(psd.stats.names, psd.stats.rms, strict=True):
        o = r["outputs"][name]
        assert o["rms_frequency_domain"] == float(rms)
        assert o["ratio_frequency_domain"] == pytest.approx(o["rms_time"] / float(rms), rel=1e-12)
        lo, hi = o["ci95_frequency_domain"]
        assert lo < float(rms) * (1 - FIT_RMS_TOLERANCE) < float(rms) * (1 + FIT_RMS_TOLERANCE) < hi
        assert o["within_frequency_domain"] == bool(lo <= o["rms_time"] <= hi)
    assert all(not n.startswith("q_") or "rms_frequency_domain" not in o for n, o in r["outputs"].items())


def test_fit_error_message_never_suggests_the_method_used(monkeypatch, seed_scenario):
    # An unstable fit names the other methods, not the one that was just used.
    from machgust.errors import ModelError
    from machgust.timedomain import statespace

    monkeypatch.setattr(statespace.StateSpaceModel, "is_stable", lambda self: False)
    with pytest.raises(ModelError) as exc:
        build_time_model(seed_scenario, method="minimum-state", reuse=False)
    msg = str(exc.value)
    assert "--method minimum-state" not in msg and "--method roger" in msg, msg


def test_continuous_and_discrete_rms_within_2pct_of_psd(which, case, request):
    # Every acceleration and load: the time model, continuous and discrete at its own step, against the
    # frequency-domain rms from the GAFs (no rational fit), both on the table of the scenario's band.
    sc, tm, filt = case
    a = request.getfixturevalue(f"{which}_psd")
    cont = _continuous_rms_by_solve(tm.continuous, filt)
    disc = stationary_rms(joint_system(tm.discrete, discretize_filter(filt, tm.dt_s)))
    for name, ref in zip(a.stats.names, a.stats.rms, strict=True):
        i = tm.continuous.output_names.index(name)
        assert cont[i] == pytest.approx(ref, rel=FIT_RMS_TOLERANCE), (sc.name, name, "continuous")
        assert disc[i] == pytest.approx(ref, rel=FIT_RMS_TOLERANCE), (sc.name, name, "discrete")


@pytest.mark.parametrize("which", ["sst", "seed"])
def test_psd_table_leaves_under_half_a_percent_of_rms_beyond_it(which, request):
    a = request.getfixturevalue(f"{which}_psd")
    assert np.all(np.asarray(a.truncation) < 0.005), dict(zip(a.stats.names, a.truncation, strict=True))


@pytest.mark.parametrize("name", ["concorde_m20", "xb70_canard_m30"])
def test_psd_table_covers_the_band_on_the_other_shipped_scenarios(name):
    from helpers import SCENARIOS
    from machgust.pipeline import load_scenario, psd

    a = psd(load_scenario(SCENARIOS / f"{name}.toml"))
    assert np.all(np.asarray(a.truncation) < 0.005), dict(zip(a.stats.names, a.truncation, strict=True))


def test_zone_delays_are_exact_on_the_held_samples():
    # The discrete model (two whole-sample inputs per fractional zone delay) against the same
    # continuous model on a grid 4× finer, where the delayed held gust is piecewise constant on the
    # fine steps (delays on multiples of dt/4): equal to rounding.
    from machgust.timedomain.discrete import Stepper
    from machgust.timedomain.statespace import StateSpaceModel, _zoh, discretize

    rng = np.random.default_rng(2)
    n_x, dt = 6, 0.01
    a = rng.standard_normal((n_x, n_x)) - 4.0 * np.eye(n_x)
    b, c, d = rng.standard_normal((n_x, 3)), rng.standard_normal((2, n_x)), rng.standard_normal((2, 3))
    delays = np.array([0.25, 1.5, 3.0]) * dt
    ss = StateSpaceModel(a, b, c, d, tuple(f"x{i}" for i in range(n_x)), ("y0", "y1"), ("-", "-"), delays, 1.0,
                         None, None)
    w = rng.standard_normal(200)
    y = Stepper(discretize(ss, dt)).run(w)
    fine = 4
    phi, gam = _zoh(a, b, 1.0 / fine, dt)
    x = np.zeros(n_x)
    ref = np.empty_like(y)
    for n in range(w.size):
        for s in range(fine):
            t = n * dt + s * dt / fine
            idx = np.floor((t - delays) / dt + 1e-9).astype(int)  # the held sample each zone sees
            u = np.where(idx >= 0, w[np.clip(idx, 0, None)], 0.0)
            if s == 0:
                # feed-through: the zone's gust at t_n, linear between the two samples it lies between
                pos = (t - delays) / dt
                lo = np.floor(pos + 1e-9).astype(int)
                fr = pos - lo
                val = lambda i: np.where(i >= 0, w[np.clip(i, 0, None)], 0.0)  # noqa: E731
                wz = (1.0 - fr) * val(lo) + fr * val(lo + 1)
                ref[n] = c @ x + d @ wz
            x = phi @ x + gam @ u
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
