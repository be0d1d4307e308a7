"""Mach-box validation against exact theory (steady 3-D, unsteady 2-D, piston) and its properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import integrate
from scipy.special import j0

from helpers import Panel, delta, rectangle, steady
from machgust.aero import coefficients as aero
from machgust.aero import machbox, theory
from machgust.aero.geometry import DIAPHRAGM, IDLE, WAKE, WING, build_grid
from machgust.errors import InputError, ModelError, ScenarioError

# --- influence coefficients ------------------------------------------------------------------


def test_steady_coefficients_match_quadrature_path():
    # The oscillatory path at vanishing frequency must reproduce the closed form; the residual is the
    # O(k̄) term itself (k̄M²·X ≈ 1e-10), so 1e-9 is tight.
    c0 = machbox.steady_coefficients(40, 40)
    c1 = machbox.influence_coefficients(40, 40, 1e-12, 2.0)
    assert_allclose(c1, c0, atol=1e-9, rtol=0)


def _brute_coefficient(i, j, kbar, mach):
    a, km = kbar * mach * mach, kbar * mach
    xlo, xhi = max(i - 0.5, 0.0), i + 0.5

    def inner(x, part):
        lo, hi = max(j - 0.5, -x), min(j + 0.5, x)
        if hi <= lo:
            return 0.0
        g = integrate.quad(lambda t: math.cos(km * x * math.cos(t)), math.asin(lo / x), math.asin(hi / x),
                           epsabs=1e-14, epsrel=1e-13)[0]
        v = np.exp(-1j * a * x) * g
        return v.real if part == 0 else v.imag

    pts = [p for p in (j - 0.5, j + 0.5) if xlo < p < xhi] or None
    re, im = (integrate.quad(inner, xlo, xhi, args=(part,), points=pts, epsabs=1e-14, epsrel=1e-13, limit=200)[0]
              for part in (0, 1))
    return (re + 1j * im) / math.pi


@pytest.mark.parametrize(("i", "j"), [(0, 0), (1, 0), (1, 1), (3, 2), (3, 3), (10, 9), (10, 10), (25, 12)])
def test_oscillatory_coefficients_match_adaptive_quadrature(i, j):
    # Independent path: nested adaptive quadrature of the kernel over the box ∩ Mach cone. Agreement
    # to 1e-12 (measured ~1e-15) shows the Mach-line splitting is exact.
    c = machbox.influence_coefficients(30, 30, 0.3, 2.0)
    assert abs(c[i, j] - _brute_coefficient(i, j, 0.3, 2.0)) < 1e-12


def test_coefficient_rows_sum_to_the_two_dimensional_value():
    # Summed over a whole row (both sides), the spanwise integral is the full Mach-cone span:
    # steady 1 per row (½ for the box's own upstream half); oscillatory ∫ e^{-iaX} J0(k̄M X) dX.
    c0 = machbox.steady_coefficients(30, 30)
    rows0 = c0[:, 0] + 2.0 * c0[:, 1:].sum(axis=1)
    assert_allclose(rows0, np.r_[0.5, np.ones(29)], atol=1e-13)
    kbar, mach = 0.2, 1.5
    c = machbox.influence_coefficients(30, 30, kbar, mach)
    rows = c[:, 0] + 2.0 * c[:, 1:].sum(axis=1)
    a, km = kbar * mach**2, kbar * mach
    f = lambda x: np.exp(-1j * a * x) * j0(km * x)  # noqa: E731
    exact = [integrate.quad_vec(f, max(i - 0.5, 0.0), i + 0.5, epsabs=1e-15)[0] for i in range(30)]
    assert_allclose(rows, exact, atol=1e-13)


# --- steady three-dimensional theory ----------------------------------------------------------


def test_rectangle_plain_method_converges_like_one_over_n():
    # NOTES: the plain method overshoots CLα by ≈ 0.67/N at βA = 1; the error must halve when N doubles.
    exact = theory.rectangle_cla(2.0, 1.0 / math.sqrt(3.0))
    errors = [steady([rectangle(2.0, 1.0)], 2.0, n, "none")[0].cl_alpha / exact - 1.0 for n in (10, 20, 40, 80)]
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(errors[-1] > 0)
    assert np.all((ratios > 1.8) & (ratios < 2.3)), ratios
    assert 0.5 < errors[-1] * 80 < 0.9


@pytest.mark.parametrize("mach", [1.2, 1.5, 2.0, 3.0])
@pytest.mark.parametrize("beta_a", [1.0, 2.0, 4.0])
def test_rectangle_within_one_percent_at_40_boxes(mach, beta_a):
    # Criterion: within 1 % at N ≤ 40 with the convergence treatment (Richardson); x_cp within 1 % of c.
    beta = math.sqrt(mach * mach - 1.0)
    aspect = beta_a / beta
    res, _ = steady([rectangle(mach, beta_a)], mach, 40)
    assert abs(res.cl_alpha / float(theory.rectangle_cla(mach, aspect)) - 1.0) < 0.01
    assert abs(res.x_cp_m - float(theory.rectangle_xcp(mach, aspect))) < 0.01


@pytest.mark.parametrize("m", [0.4, 0.7, 1.5])
def test_delta_wings_within_two_percent(m):
    # Supersonic leading edge (m > 1): 4/β. Subsonic (m < 1): 2π cotΛ / E(√(1 − m²)) — needs the diaphragm.
    mach = 2.0
    panel = delta(mach, m)
    res, setup = steady([panel], mach, 40)
    assert abs(res.cl_alpha / float(theory.delta_cla(mach, panel.le_sweep_rad)) - 1.0) < 0.02
    if m < 1.0:
        assert setup.box_counts()["diaphragm"] > 0


SUBSONIC_DELTAS = [(1.2, 0.24), (1.5, 0.65), (2.7, 0.81)]  # (M, m = β·cot Λ); 2.7/0.81 is the SST's wing


SLENDER_COARSE = pytest.mark.xfail(strict=True, reason="m = 0.24 at N = 24 has 6 boxes across the span: +1.4 %")


@pytest.mark.parametrize(("mach", "m", "n"), [
    pytest.param(*case, n, marks=SLENDER_COARSE) if (case[1], n) == (0.24, 24) else (*case, n)
    for case in SUBSONIC_DELTAS for n in (24, 30, 36, 50, 70, 100)])
def test_subsonic_leading_edge_deltas_within_one_percent_at_every_grid(mach, m, n):
    # Exact linear theory, default convergence setting; every N (the error must not oscillate with N
    # as the edge staircase did).
    panel = delta(mach, m)
    res, _ = steady([panel], mach, n)
    assert abs(res.cl_alpha / float(theory.delta_cla(mach, panel.le_sweep_rad)) - 1.0) < 0.01


@pytest.mark.parametrize(("mach", "m"), [*SUBSONIC_DELTAS, (2.0, 1.5)])
def test_plain_delta_error_is_smooth_in_the_box_count(mach, m):
    # The plain method's error at a sequence of grids: no jump larger than its own size as the
    # leading edge moves across the lattice (the staircase made N = 36 worse than N = 24).
    panel = delta(mach, m)
    exact = float(theory.delta_cla(mach, panel.le_sweep_rad))
    err = np.array([steady([panel], mach, n, "none")[0].cl_alpha / exact - 1.0 for n in (30, 36, 40, 50, 60)])
    assert np.all(np.abs(err) < 0.01), err
    assert np.abs(np.diff(err)).max() < 0.005, err


def test_pointed_tip_is_valid():
    res, _ = steady([delta(2.0, 1.5)], 2.0, 20, "none")
    assert math.isfinite(res.cl_alpha) and res.cl_alpha > 0


# --- unsteady two-dimensional theory ----------------------------------------------------------


def strip_coefficients(mach, ks, n=40, x_ref=0.0):
    """Section CL, CM of the root strip of a rectangle whose tip Mach cone misses the root strip."""
    beta = math.sqrt(mach * mach - 1.0)
    panel = Panel("w", "w", (0.0, 0.0), 1.0, 1.0, 1.2 / beta, 0.0)
    setup = aero.build_aero([panel], mach, 0.5, chordwise_boxes=n, convergence="none")
    dy = setup.grid.dy

    def shapes(x, y):
        x = np.asarray(x, float)
        on = np.broadcast_to((np.asarray(y) < dy).astype(float), x.shape)
        return np.stack([np.stack([on, -(x - x_ref) * on]), np.stack([0 * on, -on])])

    f = aero.force_integrals(setup, ks, aero.rigid_upwash(x_ref, 1.0), shapes)
    return f.total / (2.0 * dy)


@pytest.mark.parametrize("mach", [1.2, 2.0, 3.0])
def test_two_dimensional_oscillating_plate(mach):
    # Pitch about mid-chord, plunge and gust at k ≤ 0.5 against the exact 2-D kernel solution.
    # Measured errors ≤ 0.25 % of |coefficient| at N = 40; the bar is 1 %.
    ks = [0.05, 0.2, 0.5]
    got = strip_coefficients(mach, ks, x_ref=0.5)
    for ik, k in enumerate(ks):
        for c, motion in enumerate(theory.MOTIONS):
            cl, cm = theory.plate2d_coefficients(mach, k, motion, 0.5)
            assert abs(got[ik, 0, c] - cl) < 0.01 * abs(cl), (k, motion)
            assert abs(got[ik, 1, c] - cm) < 0.01 * max(abs(cm), 0.05 * abs(cl)), (k, motion)


def test_low_frequency_expansion():
    # CL = (4/β)[1 + 2ik(m/2 − a0)], m = (M² − 2)/(M² − 1): Im part to 1 % at k = 0.01 (O(k²) is 1e-4).
    mach, a0, k = 2.0, 0.25, 0.01
    beta = math.sqrt(3.0)
    m = (mach**2 - 2) / (mach**2 - 1)
    got = strip_coefficients(mach, [k], x_ref=a0)[0, 0, 0]
    assert abs(got.imag / (4 / beta * 2 * k * (m / 2 - a0)) - 1.0) < 0.01
    assert abs(got.real / (4 / beta) - 1.0) < 0.005


def test_piston_theory_limit():
    # At M = 10 the box pressures approach first-order piston theory ΔCp = −(4/M) w/U. The exact
    # theory itself differs from piston theory by ≈ (2k + 2k²)/M² (1–5 % here), so the bar is 6 %,
    # and the gap must shrink like 1/M² from M = 10 to M = 20.
    k = 0.2
    gaps = []
    for mach in (10.0, 20.0):
        beta = math.sqrt(mach * mach - 1.0)
        panel = Panel("w", "w", (0.0, 0.0), 1.0, 1.0, 1.2 / beta, 0.0)
        grid = build_grid([panel], mach, chordwise_boxes=40)
        xc, yc = grid.centres()
        w = aero.rigid_upwash(0.5, 1.0)(xc, yc, k / 0.5)
        sol = machbox.solve(grid, w, k, 0.5)
        dcp = sol.dcp()[2:-2, 0, 0]  # interior boxes of the root strip (pitch)
        piston = theory.piston_dcp(mach, w[2:-2, 0, 0])
        gaps.append(np.max(np.abs(dcp - piston)) / np.max(np.abs(piston)))
    assert gaps[0] < 0.06
    assert gaps[1] < 0.35 * gaps[0]


# --- configurations ---------------------------------------------------------------------------


def wing_and_tail():
    wing = Panel("wing", "wing", (0.0, 0.0), 4.0, 4.0, 3.0, math.radians(20.0))
    tail = Panel("tail", "tail", (9.0, 0.0), 2.5, 1.2, 1.8, math.radians(25.0))
    return [wing, tail]


def test_wing_downwash_lowers_tail_lift():
    # The wing's downwash reduces the tail's angle of attack: tail CLα with interference < without.
    panels = wing_and_tail()
    with_int = aero.rigid_coefficients(aero.build_aero(panels, 2.5, 2.0, chordwise_boxes=40), [], 24.0, 2.0, 4.0)
    without = aero.rigid_coefficients(
        aero.build_aero(panels, 2.5, 2.0, chordwise_boxes=40, interference=False), [], 24.0, 2.0, 4.0
    )
    assert with_int.surface_cl_alpha["tail"] < 0.95 * without.surface_cl_alpha["tail"]
    assert with_int.surface_cl_alpha["wing"] == pytest.approx(without.surface_cl_alpha["wing"], rel=1e-12)


def test_interference_off_equals_isolated_surfaces():
    # Each component solved alone on the same box lattice must give identical results (round-off).
    panels = wing_and_tail()
    grid = build_grid(panels, 2.5, chordwise_boxes=40)
    xc, yc = grid.centres()
    k, b = 0.3, 2.0
    w = aero.rigid_upwash(2.0, 4.0)(xc, yc, k / b)
    lattice = (grid.x0, grid.dx, grid.n_cols * grid.dy)
    for idx, panel in enumerate(panels):
        part = machbox.solve(grid, w, k, b, panels=[idx])
        alone_grid = build_grid([panel], 2.5, lattice=(grid.x0, grid.dx, 3.0))
        assert alone_grid.dy == pytest.approx(grid.dy, rel=1e-14)
        xa, ya = alone_grid.centres()
        alone = machbox.solve(alone_grid, aero.rigid_upwash(2.0, 4.0)(xa, ya, k / b), k, b)
        rows, cols = alone_grid.n_rows, min(alone_grid.n_cols, grid.n_cols)
        on = alone.types[:rows, :cols] == WING
        assert_allclose(part.dphi[:rows, :cols][on], alone.dphi[:rows, :cols][on], rtol=1e-11, atol=1e-14)
    assert lattice[1] == grid.dx


def test_columns_solved_together_equal_columns_solved_alone():
    panels = wing_and_tail()
    grid = build_grid(panels, 2.5, chordwise_boxes=30)
    xc, yc = grid.centres()
    w = aero.rigid_upwash(2.0, 4.0)(xc, yc, 0.4 / 2.0)
    together = machbox.solve(grid, w, 0.4, 2.0)
    for c in range(3):
        alone = machbox.solve(grid, w[..., c : c + 1], 0.4, 2.0)
        assert_allclose(together.dphi[..., c], alone.dphi[..., 0], rtol=1e-12, atol=1e-15)


def test_transform_march_equals_direct_summation():
    # The DCT spanwise convolution must reproduce the plain sum over every sending box and its image.
    grid = build_grid(wing_and_tail(), 2.5, chordwise_boxes=24)
    xc, yc = grid.centres()
    w = aero.rigid_upwash(2.0, 4.0)(xc, yc, 0.4 / 2.0)
    fast = machbox.solve(grid, w, 0.4, 2.0)
    slow = machbox.solve(grid, w, 0.4, 2.0, method="direct")
    assert_allclose(fast.dphi, slow.dphi, rtol=0, atol=1e-13 * np.abs(slow.dphi).max())


def test_march_of_a_tail_alone_starts_at_its_first_row_and_equals_direct_summation():
    # Solved alone, the tail's rows ahead of its leading edge hold nothing: the transform march skips
    # them, the direct sums (the reference) run over every row of the wing-and-tail grid.
    grid = build_grid(wing_and_tail(), 2.5, chordwise_boxes=24)
    types = grid.box_types([1])
    assert np.all(types[: grid.n_rows // 2] == IDLE)  # the first half of the grid is idle for the tail
    xc, yc = grid.centres()
    w = aero.rigid_upwash(2.0, 4.0)(xc, yc, 0.4 / 2.0)
    fast = machbox.solve(grid, w, 0.4, 2.0, panels=[1])
    slow = machbox.solve(grid, w, 0.4, 2.0, panels=[1], method="direct")
    assert np.abs(slow.dphi).max() > 0.0
    assert_allclose(fast.dphi, slow.dphi, rtol=0, atol=1e-13 * np.abs(slow.dphi).max())
    assert_allclose(fast.edges.dphi, slow.edges.dphi, rtol=0, atol=1e-13 * np.abs(slow.edges.dphi).max())


def test_influence_coefficients_are_kept_read_only_and_forgotten_on_request():
    machbox.clear_coefficient_cache()
    a = machbox.influence_coefficients(20, 20, 0.3, 2.0)
    assert machbox.influence_coefficients(20, 20, 0.3, 2.0) is a and not a.flags.writeable
    machbox.clear_coefficient_cache()
    b = machbox.influence_coefficients(20, 20, 0.3, 2.0)
    assert b is not a and np.array_equal(a, b)


def test_box_forces_add_up_to_the_integrated_lift():
    # The box-wise integration by parts telescopes: Σ boxes = ∬ ΔCp dA from integrate(φ = 1), per half.
    grid = build_grid(wing_and_tail(), 2.5, chordwise_boxes=30)
    xc, yc = grid.centres()
    w = aero.rigid_upwash(2.0, 4.0)(xc, yc, 0.3 / 2.0)
    sol = machbox.solve(grid, w, 0.3, 2.0)
    total = sol.integrate(np.ones((1,) + xc.shape), np.zeros((1,) + xc.shape), np.ones((1, sol.edges.x.size)))
    assert_allclose(2.0 * sol.box_forces().sum(axis=(0, 1)), total[0], rtol=1e-12)


def test_box_types_cover_wing_diaphragm_and_wake():
    grid = build_grid(wing_and_tail(), 2.5, chordwise_boxes=40)
    types = grid.box_types()
    assert {WING, DIAPHRAGM, WAKE} <= set(np.unique(types).tolist())
    # The tail sits in the wing's wake: boxes just ahead of the tail root are wake boxes.
    xc, yc = grid.centres()
    ahead = (xc[:, 0] > 4.5) & (xc[:, 0] < 9.0)
    assert np.all(types[ahead, 0] == WAKE)


def test_steady_solution_has_no_frequency_dependence_left():
    grid = build_grid([rectangle(2.0, 2.0)], 2.0, chordwise_boxes=20)
    w = -np.ones((grid.n_rows, grid.n_cols, 1), complex)
    sol = machbox.solve(grid, w, 0.0, 0.5)
    assert np.all(np.isreal(sol.dphi))


# --- bad input ----------------------------------------------------------------------------------


def test_subsonic_mach_is_refused():
    with pytest.raises(ScenarioError, match="flight.mach.*supersonic.*1.1"):
        build_grid([rectangle(2.0, 1.0)], 0.9)


def test_nan_upwash_is_refused():
    grid = build_grid([rectangle(2.0, 1.0)], 2.0, chordwise_boxes=10)
    w = np.zeros((grid.n_rows, grid.n_cols, 1), complex)
    w[3, 2, 0] = np.nan
    with pytest.raises(InputError, match="upwash"):
        machbox.solve(grid, w, 0.1, 0.5)


def test_grid_too_large_is_refused_with_an_estimate():
    with pytest.raises(ModelError, match=r"aero.chordwise_boxes: .* boxes, needing about .* GiB"):
        build_grid([rectangle(2.0, 4.0)], 2.0, chordwise_boxes=2000, max_boxes=100_000)
