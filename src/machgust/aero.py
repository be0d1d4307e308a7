"""Aerodynamic stage: Mach-box solves of a configuration and their force integrals.

:func:`build_aero` turns a scenario into box grids; :func:`force_integrals` solves any set of
normalwash columns at a list of reduced frequencies and returns ∬ φ_h ΔCp dA for any set of
weighting shapes — the one routine behind rigid-body coefficients (``machgust aero``) and
generalized aerodynamic forces (``machgust gaf``).

Convergence: the plain Mach box converges like 1/N in the box count (N chordwise boxes). With
``aero.convergence = "richardson"`` every integrated quantity is also computed on a grid of about
half the density and extrapolated, F = (h₂F₁ − h₁F₂)/(h₂ − h₁), h the box chord; distributions
(ΔΦ, ΔCp per box) come from the fine grid.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .geometry import DIAPHRAGM, WAKE, WING, BoxGrid, build_grid, memory_estimate_bytes
from .machbox import MachBoxSolution, influence_coefficients, solve_many

Upwash = Callable[[np.ndarray, np.ndarray, float], np.ndarray]
"""(x [m], y [m], ω/U [1/m]) → normalwash w/U, complex (..., n_up), at the given points."""
Shapes = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(x [m], y [m]) → (φ, ∂φ/∂x [1/m]) stacked, float (2, n_h, ...), at the given points."""


@dataclass(frozen=True)
class AeroSetup:
    """Box grids and options for one configuration at one Mach number.

    Attributes
    ----------
    grid : the working grid; ``coarse`` the half-density grid for Richardson (None when off).
    b_ref_m : reference length b_ref [m] (reduced frequency k = ω·b_ref/U).
    groups : panel indices solved together — one group of all panels with interference, one
        group per component without.
    """

    grid: BoxGrid
    coarse: BoxGrid | None
    b_ref_m: float
    groups: tuple[tuple[int, ...], ...]

    @property
    def interference(self) -> bool:
        return len(self.groups) == 1 and len(self.groups[0]) == len(self.grid.panels)

    def box_counts(self) -> dict[str, int]:
        """Return the number of wing, diaphragm and wake boxes of the working grid."""
        counts = {"wing": 0, "diaphragm": 0, "wake": 0}
        for group in self.groups:
            types = self.grid.box_types(list(group))
            counts["wing"] += int(np.sum(types == WING))
            counts["diaphragm"] += int(np.sum(types == DIAPHRAGM))
            counts["wake"] += int(np.sum(types == WAKE))
        return counts


def build_aero(
    surfaces: Sequence,
    mach: float,
    b_ref_m: float,
    *,
    chordwise_boxes: int | None = None,
    box_chord_m: float | None = None,
    interference: bool = True,
    convergence: str = "richardson",
) -> AeroSetup:
    """Return the :class:`AeroSetup` of a set of panels (scenario ``[[surfaces]]``)."""
    if convergence not in ("richardson", "none"):
        raise InputError(f"convergence: {convergence!r} is not one of 'richardson', 'none'")
    grid = build_grid(surfaces, mach, chordwise_boxes=chordwise_boxes, box_chord_m=box_chord_m)
    coarse = None
    if convergence == "richardson":
        coarse = build_grid(surfaces, mach, box_chord_m=2.0 * grid.dx)
        if coarse.dx <= grid.dx * 1.2:
            coarse = None  # too few boxes to halve: the fine grid stands alone
    comp = grid.panel_component()
    if interference:
        groups: tuple[tuple[int, ...], ...] = (tuple(range(len(grid.panels))),)
    else:
        groups = tuple(tuple(int(i) for i in np.flatnonzero(comp == c)) for c in range(len(grid.components)))
    return AeroSetup(grid, coarse, float(b_ref_m), groups)


def aero_from_scenario(scenario, *, interference: bool | None = None) -> AeroSetup:
    """Return the :class:`AeroSetup` of a scenario (``interference`` overrides ``aero.interference``)."""
    opts = scenario.aero
    return build_aero(
        scenario.surfaces,
        scenario.flight.mach,
        scenario.reference.b_ref_m,
        chordwise_boxes=opts.chordwise_boxes,
        box_chord_m=opts.box_chord_m,
        interference=opts.interference if interference is None else interference,
        convergence=opts.convergence,
    )


@dataclass(frozen=True)
class ForceIntegrals:
    """∬ φ_h ΔCp dA [m²] (both halves) for every weighting shape h and normalwash column c.

    Attributes
    ----------
    k : float (n_k,) reduced frequencies.
    total : complex (n_k, n_h, n_up).
    by_panel : complex (n_k, n_panels, n_h, n_up) — each panel's share (sums to ``total``).
    solutions : the fine-grid solutions, one list of group solutions per k (kept on request).
    """

    k: np.ndarray
    total: np.ndarray
    by_panel: np.ndarray
    solutions: tuple[tuple[MachBoxSolution, ...], ...] | None


def force_integrals(
    setup: AeroSetup,
    k: Sequence[float],
    upwash: Upwash,
    shapes: Shapes,
    *,
    keep_solutions: bool = False,
    progress: Callable[[int], None] | None = None,
) -> ForceIntegrals:
    """Return ∬ φ_h ΔCp_c dA for normalwash columns ``upwash`` and weights ``shapes``.

    One multi-column solve per reduced frequency and grid (and per component group without
    interference); coefficients are computed once per (grid, k).
    """
    ks = np.asarray(k, dtype=float)
    if ks.ndim != 1 or ks.size == 0 or not np.all(np.isfinite(ks)) or np.any(ks < 0):
        raise InputError("k: expected a non-empty list of finite reduced frequencies ≥ 0")
    fine = _integrate_grid(setup, setup.grid, ks, upwash, shapes, keep_solutions, progress)
    total, by_panel, sols = fine
    if setup.coarse is not None:
        c_total, c_panel, _ = _integrate_grid(setup, setup.coarse, ks, upwash, shapes, False, None)
        h1, h2 = setup.grid.dx, setup.coarse.dx
        total = (h2 * total - h1 * c_total) / (h2 - h1)
        by_panel = (h2 * by_panel - h1 * c_panel) / (h2 - h1)
    return ForceIntegrals(ks, total, by_panel, sols if keep_solutions else None)


def _integrate_grid(setup, grid, ks, upwash, shapes, keep, progress):
    xc, yc = grid.centres()
    w_at = [np.asarray(upwash(xc, yc, float(kk) / setup.b_ref_m)) for kk in ks]
    n_up = w_at[0].shape[-1]
    sh = np.asarray(shapes(xc, yc))
    n_h = sh.shape[1]
    n_p = len(grid.panels)
    total = np.zeros((ks.size, n_h, n_up), complex)
    by_panel = np.zeros((ks.size, n_p, n_h, n_up), complex)
    kept = []
    n_span = min(2 * grid.n_cols, grid.n_rows)
    chunk = max(1, int(_MARCH_BYTES // max(memory_estimate_bytes(grid.n_rows, grid.n_cols, n_up), 1)))
    for k0 in range(0, ks.size, chunk):
        block = range(k0, min(ks.size, k0 + chunk))
        coeffs = [influence_coefficients(grid.n_rows, n_span, float(ks[ik]) / setup.b_ref_m * grid.dx / grid.beta**2,
                                         grid.mach) for ik in block]
        parts = [solve_many(grid, [w_at[ik] for ik in block], [float(ks[ik]) for ik in block], setup.b_ref_m,
                            panels=list(group), coefficients=coeffs) for group in setup.groups]
        for j, ik in enumerate(block):
            for group, sols in zip(setup.groups, parts, strict=True):
                sol = sols[j]
                edge_sh = np.asarray(shapes(sol.edges.x, (sol.edges.col + 0.5) * grid.dy))
                by_panel[ik, list(group)] = sol.integrate_panels(sh[0], sh[1], edge_sh[0], list(group))
            total[ik] = by_panel[ik].sum(axis=0)
            if keep:
                kept.append(tuple(sols[j] for sols in parts))
            if progress is not None:
                progress(1)
    return total, by_panel, tuple(kept) if keep else None


_MARCH_BYTES = 512 * 2**20
"""Working memory [bytes] one march over several reduced frequencies may take (they go in chunks)."""


def rigid_upwash(x_ref_m: float, c_ref_m: float) -> Upwash:
    """Return normalwash columns (pitch, plunge, gust) per unit amplitude.

    Pitch: 1 rad nose-up about x_ref, z = −(x − x_ref): w/U = −1 − i(ω/U)(x − x_ref).
    Plunge: h = c_ref upward: w/U = i(ω/U)·c_ref. Gust: w_g = U·exp(iω(t − x/U)), phase zero at
    x = 0: w/U = −exp(−i(ω/U)x).
    """

    def columns(x: np.ndarray, y: np.ndarray, wu: float) -> np.ndarray:
        pitch = -1.0 - 1j * wu * (x - x_ref_m)
        plunge = np.full(np.shape(x), 1j * wu * c_ref_m)
        gust = -np.exp(-1j * wu * x)
        return np.stack([pitch, plunge, gust], axis=-1)

    return columns


def lift_moment_shapes(x_ref_m: float, c_ref_m: float) -> Shapes:
    """Return weights (1, −(x − x_ref)/c_ref): ∬ weight·ΔCp dA = (CL, CM)·S_ref."""

    def shapes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        phi = np.stack([np.ones_like(x), -(x - x_ref_m) / c_ref_m])
        slope = np.stack([np.zeros_like(x), np.full_like(x, -1.0 / c_ref_m)])
        return np.stack([phi, slope])

    return shapes


@dataclass(frozen=True)
class RigidCoefficients:
    """Rigid-body aerodynamic coefficients of a configuration.

    Attributes
    ----------
    k : float (n_k,).
    cl, cm : complex (n_k, 3) — CL and CM for (pitch [per rad], plunge [per h = c_ref],
        gust [per W_g = U]).
    cl_alpha, cm_alpha : steady slopes [1/rad]; ``x_cp_m`` the centre of pressure [m].
    surface_cl_alpha : dict panel name → steady CL_alpha share on S_ref [1/rad].
    """

    k: np.ndarray
    cl: np.ndarray
    cm: np.ndarray
    cl_alpha: float
    cm_alpha: float
    x_cp_m: float
    surface_cl_alpha: dict[str, float]


def rigid_coefficients(setup: AeroSetup, k: Sequence[float], area_m2: float, x_ref_m: float, c_ref_m: float,
                       progress: Callable[[int], None] | None = None) -> RigidCoefficients:
    """Return pitch/plunge/gust CL and CM at reduced frequencies ``k`` plus steady slopes."""
    ks = np.asarray(k, dtype=float)
    all_k = np.concatenate([[0.0], ks])
    f = force_integrals(setup, all_k, rigid_upwash(x_ref_m, c_ref_m), lift_moment_shapes(x_ref_m, c_ref_m),
                        progress=progress)
    coef = f.total / area_m2
    steady = coef[0]
    cl_alpha = float(steady[0, 0].real)
    cm_alpha = float(steady[1, 0].real)
    x_cp = x_ref_m - cm_alpha * c_ref_m / cl_alpha if cl_alpha != 0.0 else math.nan
    names = [p.name for p in setup.grid.panels]
    shares = {n: float(f.by_panel[0, i, 0, 0].real / area_m2) for i, n in enumerate(names)}
    return RigidCoefficients(ks, coef[1:, 0, :], coef[1:, 1, :], cl_alpha, cm_alpha, x_cp, shares)
