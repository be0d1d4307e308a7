"""The gust columns of the time model as a tap line through a low-pass (machgust.timedomain.gust_taps)."""

import math

import numpy as np
import pytest

from machgust.timedomain import gust_taps as G
from machgust.timedomain import rfa_statespace as rfa_time
from machgust.timedomain.model import fit_summary


def test_lag_form_realises_the_tap_line():
    # The low-pass states in the fitted aerodynamics' form (lag states driven by the input rate, columns
    # per unit w/U), summed over the taps with their delays, are the tap line's transfer: algebra only,
    # so round-off (1e-12 of the peak).
    rng = np.random.default_rng(2)
    u = 700.0
    line = G.TapLine(np.arange(9) * 0.004, rng.standard_normal((3, 9)), 2 * math.pi * 40.0, np.zeros(3))
    a, b, c, d0 = line.lag_form(u)
    ss = rfa_time.AeroStateSpace(a, b, c, d0, np.zeros_like(d0), np.zeros_like(d0))
    omega = np.linspace(0.0, 2 * math.pi * 200.0, 97)
    q = rfa_time.aero_transfer(ss, 1j * omega)  # (n_ω, rows, taps) per unit w/U
    got = np.einsum("wrt,wt->wr", q, np.exp(-1j * omega[:, None] * line.delays_s[None, :])) / u
    want = line.transfer(omega)
    assert np.abs(got - want).max() < 1e-12 * np.abs(want).max()
    # no feed-through: the gust reaches the forces through the low-pass only
    assert np.all(d0 + c @ b == 0.0)


@pytest.mark.parametrize("which", ["sst", "seed"])
def test_the_time_models_fit_meets_one_percent_on_every_element(which, request):
    # Against the Mach-box table: every row's gust transfer (modes, loads, hinges; zones summed with
    # their delays) within 1 % of its max over the table, the Roger fit of the motion columns within 1 %
    # of each element's max, and the aircraft's GAF matrix [Q_hj | Q_hg] of the realised model likewise.
    tm = request.getfixturevalue(f"{which}_time_model")
    taps = tm.continuous.aero.taps
    assert taps is not None and taps.errors.max() < 0.01, taps.errors
    r = fit_summary(tm)
    assert r["gust_fit"] == "taps" and r["gust_zones"] == taps.n_taps
    assert r["gust_rows_max_rel_error"] == float(taps.errors.max())
    assert r["max_rel_error"] < 0.01 and r["gaf_max_rel_error"] < 0.01, r["gaf_elements"]
    assert r["stable"]


@pytest.mark.parametrize("which", ["sst", "seed"])
def test_the_gust_forces_fall_off_beyond_the_table(which, request):
    # Beyond the taper (1.6 × the table's top) the realised gust transfer of every row stays under that
    # row's largest value over the table, to 100 × the top (the low-pass then takes it down 40 dB a decade).
    tm = request.getfixturevalue(f"{which}_time_model")
    ss = tm.continuous
    taps, tab = ss.aero.taps, ss.table
    om_tab = tab.k * ss.velocity_mps / tm.b_ref_m
    peak = np.abs(G.table_gust_transfer(tab, om_tab, ss.velocity_mps, tm.b_ref_m)).max(axis=0)
    beyond = np.linspace(G.TRANSITION * om_tab[-1], 100.0 * om_tab[-1], 20_000)
    assert np.all(np.abs(taps.transfer(beyond)).max(axis=0) < peak)
    far = np.linspace(10.0 * om_tab[-1], 100.0 * om_tab[-1], 5000)
    assert np.all(np.abs(taps.transfer(far)).max(axis=0) < 0.1 * peak)


def test_the_zones_fit_is_still_available(seed_scenario):
    # gust_fit="zones": the table's zones fitted with the modes (the former representation), for
    # comparison; an unknown value is a one-line error naming the option.
    from machgust.errors import InputError
    from machgust.timedomain.model import build_time_model

    tm = build_time_model(seed_scenario, gust_fit="zones")
    assert tm.continuous.aero.taps is None and tm.continuous.n_zones == tm.continuous.table.n_zones
    assert fit_summary(tm)["gust_fit"] == "zones"
    with pytest.raises(InputError, match="--gust-fit"):
        build_time_model(seed_scenario, gust_fit="fir")
