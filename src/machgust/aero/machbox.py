"""Mach-box supersonic unsteady lifting-surface aerodynamics (seed eqs. 3–9).

The potential jump at the centre of box (m, n) is, with the upwash constant over each box
(seed eq. 4),

    ΔΦ(m, n)/U = −(2·dx/β) Σ_{ν ≤ m, μ} C(m − ν, |n − μ|) · s(ν, μ),

where s = w/U is the box's normalwash strength (area-weighted on partial boxes) and the sum over μ
includes the mirror image of the half model (symmetric motions). C depends only on the index offset,
so it is computed once per (M, k) for all offsets (:func:`influence_coefficients`).

Rows are independent of each other within a row (a box's own row influences it only through
itself), so the solution marches downstream row by row. Off-wing boxes get the unknown upwash that
makes ΔΦ = 0 (Evvard diaphragm, ahead of subsonic edges and beyond tips) or that makes ΔΦ equal
the trailing-edge value convected downstream (wake, seed eq. 9). The spanwise convolution of every
earlier row with its coefficient row is done in Fourier space, so a row costs O(m · n_fft · n_up).
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.polynomial.legendre import leggauss
from scipy import fft as sfft
from scipy.special import gammaln, j0, jv

from machgust.aero.geometry import DIAPHRAGM, IDLE, WAKE, WING, BoxGrid
from machgust.errors import InputError

_N_X = 16  # Gauss points per box in the streamwise integral (cosine-mapped; see below)


def steady_coefficients(n_rows: int, n_span: int) -> np.ndarray:
    """Return the steady influence coefficients C(i, j), float (n_rows, n_span), in closed form.

    C(i, j) = (1/π) ∬ dX dY / √(X² − Y²) over the part of box (i, j) inside the Mach cone, in
    Mach-box units (X = streamwise offset / dx, Y = spanwise offset / dy). With
    P(i, s) = (1/π) ∫ arcsin(min(s/X, 1)) dX over the box's streamwise extent, C(i, 0) = 2P(i, ½)
    and C(i, j) = P(i, j + ½) − P(i, j − ½); ∫ arcsin(s/X) dX = X·arcsin(s/X) + s·arccosh(X/s).
    """
    i = np.arange(n_rows, dtype=float)[:, None]
    s = np.arange(n_span, dtype=float)[None, :] + 0.5
    lo, hi = np.maximum(i - 0.5, 0.0), i + 0.5

    def antider(x: np.ndarray) -> np.ndarray:
        r = np.maximum(x / s, 1.0)
        return x * np.arcsin(np.minimum(s / np.maximum(x, 1e-300), 1.0)) + s * np.arccosh(r)

    inside = s <= lo  # the Mach line s = X does not enter the box's streamwise extent
    p = np.where(inside, (antider(hi) - antider(lo)) / math.pi, 0.5 * (hi - lo))
    return _p_to_c(p, n_span)


def _p_to_c(p: np.ndarray, n_span: int) -> np.ndarray:
    c = np.empty_like(p)
    c[:, 0] = 2.0 * p[:, 0]
    c[:, 1:] = p[:, 1:] - p[:, :-1]
    return c[:, :n_span]


def _bessel_terms(z_max: float, tol: float = 1e-17) -> int:
    """Return how many terms n of Σ J_2n(z) make the rest < tol for z ≤ z_max."""
    if z_max <= 0.0:
        return 0
    n = 1
    while 2 * n * math.log(z_max / 2.0) - gammaln(2 * n + 1) > math.log(tol) or 2 * n < z_max:
        n += 1
    return n + 1


COEFFICIENT_CACHE_BYTES = 256 * 2**20
"""Most memory [bytes] the influence coefficients kept for reuse take (least recently used go first)."""
_coefficient_cache: OrderedDict[tuple[int, int, float, float], np.ndarray] = OrderedDict()
_coefficient_lock = threading.Lock()


def clear_coefficient_cache() -> None:
    """Forget the influence coefficients kept for reuse (timings then include computing them)."""
    with _coefficient_lock:
        _coefficient_cache.clear()


def influence_coefficients(n_rows: int, n_span: int, kbar: float, mach: float) -> np.ndarray:
    """Return the influence coefficients C(i, j), complex (n_rows, n_span), read-only.

    The same grid and reduced frequency recur within a process (a study with and without
    interference, the grids of a convergence check, the stages of a run), so the last arrays are
    kept up to :data:`COEFFICIENT_CACHE_BYTES` and returned again for equal arguments.
    """
    key = (int(n_rows), int(n_span), float(kbar), float(mach))
    with _coefficient_lock:
        hit = _coefficient_cache.get(key)
        if hit is not None:
            _coefficient_cache.move_to_end(key)
            return hit
    c = _influence_coefficients(*key)
    c.setflags(write=False)
    with _coefficient_lock:
        _coefficient_cache[key] = c
        total = sum(v.nbytes for v in _coefficient_cache.values())
        while total > COEFFICIENT_CACHE_BYTES and len(_coefficient_cache) > 1:
            total -= _coefficient_cache.popitem(last=False)[1].nbytes
    return c


def _influence_coefficients(n_rows: int, n_span: int, kbar: float, mach: float) -> np.ndarray:
    """Return the oscillatory influence coefficients C(i, j), complex (n_rows, n_span).

    C(i, j) = (1/π) ∬ exp(−i·k̄M²X) cos(k̄M·√(X² − Y²)) / √(X² − Y²) dX dY over box (i, j) ∩ Mach
    cone, Mach-box units, k̄ = ω·dx/(U·β²) (seed eq. 4 with the kernel of eq. 3).

    With Y = X sin θ the spanwise integral is G(X, s) = ∫₀^θs cos(k̄M X cos θ) dθ,
    θs = arcsin(min(s/X, 1)), summed as a series in J_2n(k̄M X) to round-off. The streamwise
    integral over each box has a square-root singularity where the Mach line s = X enters it; the
    map X = a + (1 − cos t)/2 turns it into an analytic integrand in t, integrated by Gauss–Legendre.
    """
    if kbar == 0.0:
        return steady_coefficients(n_rows, n_span).astype(complex)
    a = kbar * mach * mach
    km = kbar * mach
    n_terms = _bessel_terms(km * (n_rows + 0.5))
    u, wu = leggauss(_N_X)
    # Rows i ≥ 1: X ∈ [i − ½, i + ½], cosine map t ∈ [0, π].
    t = 0.5 * math.pi * (u + 1.0)
    xi_rel = 0.5 * (1.0 - np.cos(t))  # in [0, 1]
    wx = wu * 0.25 * math.pi * np.sin(t)
    p = np.empty((n_rows, n_span), complex)
    # Row 0: X ∈ [0, ½], the whole Mach-cone span lies inside the box: G = (π/2)·J0(k̄M X).
    x0 = 0.25 * (u + 1.0)
    p[0, :] = 0.5 * np.sum(0.25 * wu * np.exp(-1j * a * x0) * j0(km * x0))
    s_all = np.arange(n_span) + 0.5
    orders = 2 * np.arange(n_terms + 1)
    chunk = max(1, int(4_000_000 // (_N_X * max(n_span, 1) * 4)))
    for r0 in range(1, n_rows, chunk):
        rows = np.arange(r0, min(n_rows, r0 + chunk))
        X = (rows[:, None] - 0.5) + xi_rel[None, :]  # (nr, nx)
        phase = np.exp(-1j * a * X) * wx[None, :]  # (nr, nx)
        bessel = jv(orders[:, None, None], km * X[None])  # J_2n(z), (n_terms + 1, nr, nx)
        p[rows, :] = (0.5 * np.sum(phase * bessel[0], axis=1))[:, None]  # s ≥ X: whole span
        n_part = min(n_span, int(rows[-1]))  # s = l + ½ ≤ i − ½ needs l ≤ i − 1
        if n_part == 0:
            continue
        rho = np.minimum(s_all[None, None, :n_part] / X[:, :, None], 1.0)  # sin θs, (nr, nx, ns)
        g = np.arcsin(rho) * bessel[0][..., None]
        # Jacobi–Anger: cos(z cos θ) = J0(z) + 2 Σ (−1)^n J_2n(z) cos 2nθ, integrated to θs;
        # sin 2nθs = Im(e^{2iθs})^n with e^{2iθs} = 1 − 2ρ² + 2iρ√(1 − ρ²).
        e2 = (1.0 - 2.0 * rho * rho) + 2j * rho * np.sqrt(1.0 - rho * rho)
        power = np.ones_like(e2)
        for n in range(1, n_terms + 1):
            power *= e2
            g += ((-1.0) ** n / n) * bessel[n][..., None] * power.imag
        part = np.einsum("rx,rxs->rs", phase, g) / math.pi
        keep = s_all[None, :n_part] <= rows[:, None] - 0.5
        p[rows, :n_part] = np.where(keep, part, p[rows, :n_part])
    return _p_to_c(p, n_span)


@dataclass(frozen=True)
class TrailingEdges:
    """Edge crossings of the box columns where ΔΦ ≠ 0: every trailing edge, and the leading edge
    of a surface that starts inside a wake. One entry per (column, edge).

    Attributes
    ----------
    col : int (n_te,) column index n.
    x : float (n_te,) edge x at the column centre [m].
    width : float (n_te,) spanwise width of the edge in that column [m], signed: positive for
        trailing edges, negative for leading edges (the lower limit of the integration by parts).
    panel : int (n_te,) panel whose trailing edge it is.
    dphi : complex (n_te, n_up) ΔΦ/U at the edge [m] (extrapolated from the last box centres to a
        trailing edge; the convected wake value at a leading edge).
    """

    col: np.ndarray
    x: np.ndarray
    width: np.ndarray
    panel: np.ndarray
    dphi: np.ndarray


@dataclass(frozen=True)
class MachBoxSolution:
    """ΔΦ on every box for every upwash column, and what force integration needs.

    Attributes
    ----------
    grid : the box grid.
    k : reduced frequency ω·b_ref/U; ``omega_over_u`` = ω/U [1/m].
    dphi : complex (n_rows, n_cols, n_up) — ΔΦ/U [m] at box centres per unit normalwash w/U.
    strength : complex (n_rows, n_cols, n_up) — box normalwash strength s = w/U (solved on
        diaphragm and wake boxes).
    types : int (n_rows, n_cols) — WING, DIAPHRAGM, WAKE or IDLE.
    area : float (n_rows, n_cols) — lifting area of each box [m²] (one side).
    edges : trailing-edge data.
    """

    grid: BoxGrid
    k: float
    omega_over_u: float
    dphi: np.ndarray
    strength: np.ndarray
    types: np.ndarray
    area: np.ndarray
    edges: TrailingEdges

    def dcp(self) -> np.ndarray:
        """Return the lifting pressure ΔCp at box centres, complex (n_rows, n_cols, n_up).

        ΔCp = (2/U)(iω/U + ∂/∂x)ΔΦ (seed eq. 10 divided by q); ∂/∂x by central differences along
        each column. Forces do not use it: they integrate ΔΦ by parts (seed eq. 12).
        """
        ddx = np.gradient(self.dphi, self.grid.dx, axis=0)
        return 2.0 * (1j * self.omega_over_u * self.dphi + ddx) * (self.types == WING)[..., None]

    def box_forces(self) -> np.ndarray:
        """Return each box's share of ∬ ΔCp dA [m²] (one half), complex (n_rows, n_cols, n_up).

        Box-wise integration by parts (seed eq. 12's {ΔΦ} term): over the lifting part of a box,
        ∬ ΔCp dA = 2[(iω/U) ΔΦ/U·A + Σ w·(ΔΦ/U|back − ΔΦ/U|front)], with ΔΦ on a box edge the mean of
        the two neighbouring centres. Each trailing edge of :attr:`edges` telescopes with its width
        w over its own run of boxes in the column: from the leading edge of the same panel in that
        column (its value in front) or else from the start of the column's run, to the edge (its
        value behind). Summed over a column the terms telescope, so the boxes add up exactly to
        :meth:`integrate` with φ = 1. For load summation.
        """
        wing = self.types == WING
        n_rows = wing.shape[0]
        phi = self.dphi
        mid = np.zeros((n_rows + 1,) + phi.shape[1:], phi.dtype)  # ΔΦ on the box edges (rows ± ½)
        both = wing[1:] & wing[:-1]
        mid[1:-1][both] = (0.5 * (phi[1:] + phi[:-1]))[both]
        e = self.edges
        xc = self.grid.x0 + (np.arange(n_rows) + 0.5) * self.grid.dx
        out = 1j * self.omega_over_u * phi * self.area[..., None]
        for i in np.flatnonzero(e.width > 0):
            col, x, w_edge, p = int(e.col[i]), float(e.x[i]), float(e.width[i]), int(e.panel[i])
            rows = np.flatnonzero(wing[:, col])
            ahead = rows[xc[rows] < x]
            if ahead.size == 0:  # a column with lifting area but no wing box: the box with most area
                m = int(np.argmax(self.area[:, col]))
                out[m, col] += w_edge * e.dphi[i]
                continue
            m = int(ahead.max())
            start, front = m, np.zeros_like(e.dphi[i])
            while start > 0 and wing[start - 1, col]:
                start -= 1
            lead = np.flatnonzero((e.col == col) & (e.panel == p) & (e.width < 0) & (e.x < x))
            if lead.size:
                j = lead[np.argmax(e.x[lead])]
                after = rows[(xc[rows] > e.x[j]) & (rows <= m)]
                if after.size:
                    start, front = int(after.min()), e.dphi[j]
            edges = mid[start : m + 2, col].copy()
            edges[0], edges[-1] = front, e.dphi[i]
            out[start : m + 1, col] += w_edge * (edges[1:] - edges[:-1])
        return 2.0 * out

    def integrate_panels(self, phi: np.ndarray, dphi_dx: np.ndarray, phi_edge: np.ndarray,
                         panels: list[int]) -> np.ndarray:
        """Return :meth:`integrate` for each of ``panels`` at once, complex (n_panels, n_h, n_up)."""
        live = self.area > 0
        area = np.moveaxis(self.grid.fraction[:, :, panels], -1, 0) * self.grid.box_area * live
        g = (1j * self.omega_over_u * phi - dphi_dx).reshape(phi.shape[0], -1)  # (n_h, boxes)
        weights = (area.reshape(len(panels), 1, -1) * g[None]).reshape(-1, g.shape[1])  # (p·h, boxes)
        return self._by_parts(weights, phi_edge, panels)

    def integrate_weights(self, phi_area: np.ndarray, slope_area: np.ndarray, phi_edge: np.ndarray,
                          panels: list[int]) -> np.ndarray:
        """Return :meth:`integrate_panels` for weights given as exact box integrals, complex
        (n_panels, n_h, n_up): for shapes that are not smooth across a box (a flap's hinge line).

        Parameters
        ----------
        phi_area, slope_area : float (n_panels, n_h, n_rows, n_cols) — ∬ φ_h dA [m²] and
            ∬ ∂φ_h/∂x dA [m] over each box's part on each of ``panels``.
        phi_edge : float (n_h, n_te) — φ_h at the edges ``edges``, averaged over each edge's width.
        """
        live = (self.area > 0)[None, None]
        g = (1j * self.omega_over_u * phi_area - slope_area) * live
        # Such shapes (flaps) cover few boxes: sum over those only (a small product that BLAS does not
        # thread; threaded, the full one was slower by orders of magnitude on busy cores).
        return self._by_parts(g.reshape(-1, self.grid.n_boxes), phi_edge, panels, sparse=True)

    def _by_parts(self, weights: np.ndarray, phi_edge: np.ndarray, panels: list[int],
                  sparse: bool = False) -> np.ndarray:
        """Return 4·(Σ_boxes weight·ΔΦ/U + Σ_edges φ·width·ΔΦ/U) (seed eq. 12 by parts), complex
        (n_panels, n_h, n_up), for box weights (p·h, boxes) = ∬ (iω/U·φ − ∂φ/∂x) dA per panel
        (``sparse``: summed over the boxes with a nonzero weight only)."""
        n_h = phi_edge.shape[0]
        dphi = self.dphi.reshape(-1, self.dphi.shape[-1])
        if sparse:
            used = np.flatnonzero(np.any(weights != 0, axis=0))
            weights, dphi = weights[:, used], dphi[used]
        surf = (weights @ dphi).reshape(len(panels), n_h, -1)
        width = self.edges.width[None, :] * (self.edges.panel[None, :] == np.asarray(panels)[:, None])
        edge = np.einsum("ht,pt,tc->phc", phi_edge, width, self.edges.dphi)
        return 4.0 * (surf + edge)

    def integrate(
        self, phi: np.ndarray, dphi_dx: np.ndarray, phi_edge: np.ndarray, panel: int | None = None
    ) -> np.ndarray:
        """Return ∬ φ_h ΔCp dA over both halves [m²], complex (n_h, n_up), by parts (seed eq. 12).

        ∬ φ ΔCp dA = 2·2 [ (iω/U) ∬ φ ΔΦ/U dA − ∬ ∂φ/∂x ΔΦ/U dA + ∫ (φ ΔΦ/U)_TE dy ] per half,
        with ΔΦ = 0 on leading edges, so no x-derivative of ΔΦ is taken. Multiply by q for
        generalized forces [N per unit w/U].

        Parameters
        ----------
        phi, dphi_dx : float (n_h, n_rows, n_cols) mode shapes and streamwise slopes [1/m] at box
            centres (dimensionless shapes).
        phi_edge : float (n_h, n_te) mode shapes at the trailing-edge points ``edges``.
        panel : restrict the integral to one panel's area and trailing edge (default: all).
        """
        if panel is None:
            area, on_edge = self.area, np.ones(self.edges.col.shape, bool)
        else:
            area = self.grid.fraction[:, :, panel] * self.grid.box_area * (self.area > 0)
            on_edge = self.edges.panel == panel
        g = 1j * self.omega_over_u * phi - dphi_dx
        surf = np.einsum("hmn,mn,mnc->hc", g, area, self.dphi)
        width = self.edges.width * on_edge
        edge = np.einsum("ht,t,tc->hc", phi_edge, width, self.edges.dphi)
        return 4.0 * (surf + edge)


def solve(
    grid: BoxGrid,
    upwash: np.ndarray,
    k: float,
    b_ref_m: float,
    *,
    panels: list[int] | None = None,
    coefficients: np.ndarray | None = None,
    method: str = "dct",
) -> MachBoxSolution:
    """Return the Mach-box solution for normalwash columns ``upwash`` at reduced frequency ``k``.

    Parameters
    ----------
    grid : box grid (:func:`machgust.aero.geometry.build_grid`).
    upwash : complex (n_rows, n_cols, n_up) — normalwash w/U at box centres; read on wing boxes.
    k : reduced frequency ω·b_ref/U (≥ 0).
    b_ref_m : reference length b_ref [m].
    panels : panel indices forming the lifting surface (default: all) — the rest is absent.
    coefficients : precomputed :func:`influence_coefficients` for this grid and k (optional).
    method : "dct" (spanwise convolution by transforms, the default) or "direct" (plain sums over
        every sending box: the reference the fast path is tested and benchmarked against).
    """
    return solve_many(grid, [upwash], [k], b_ref_m, panels=panels,
                      coefficients=None if coefficients is None else [coefficients], method=method)[0]


def solve_many(
    grid: BoxGrid,
    upwash: Sequence[np.ndarray],
    ks: Sequence[float],
    b_ref_m: float,
    *,
    panels: list[int] | None = None,
    coefficients: Sequence[np.ndarray] | None = None,
    method: str = "dct",
) -> list[MachBoxSolution]:
    """Return :func:`solve` at several reduced frequencies ``ks`` at once (one march of the grid for
    all of them: the same solutions, for a fraction of the per-row cost).

    ``upwash`` holds one complex (n_rows, n_cols, n_up) array per k, the same n_up for all;
    ``coefficients`` optionally one :func:`influence_coefficients` array per k.
    """
    if method not in ("dct", "direct"):
        raise InputError(f"method: {method!r} is not one of 'dct', 'direct'")
    ks = [float(k) for k in ks]
    shape = (grid.n_rows, grid.n_cols)
    cols = []
    for w in upwash:
        w = np.asarray(w)
        if w.ndim == 2:
            w = w[..., None]
        if w.shape[:2] != shape:
            raise InputError(f"upwash: shape {w.shape} does not match the box grid {shape}")
        if not np.all(np.isfinite(w)):
            raise InputError("upwash: contains NaN or inf")
        cols.append(w)
    if len(cols) != len(ks) or len({c.shape[2] for c in cols}) != 1:
        raise InputError("upwash: expected one array per k, each with the same number of columns")
    for k in ks:
        if not (math.isfinite(k) and k >= 0.0):
            raise InputError(f"k: {k} is not a finite reduced frequency ≥ 0")
    eb = _edge_boxes(grid, panels)
    n_span = min(2 * grid.n_cols, grid.n_rows)
    wu = np.array(ks) / b_ref_m
    if coefficients is None:
        coefficients = [influence_coefficients(grid.n_rows, n_span, w * grid.dx / grid.beta**2, grid.mach) for w in wu]
    C = np.stack([np.asarray(c) for c in coefficients])
    n_up = cols[0].shape[2]
    psi, strength, edges = _march(grid, C, np.concatenate(cols, axis=2), eb, np.repeat(wu, n_up), panels,
                                  method == "direct")
    scale = -2.0 * grid.dx / grid.beta
    area = eb.frac * grid.box_area
    out = []
    for i, k in enumerate(ks):
        sl = slice(i * n_up, (i + 1) * n_up)
        te = TrailingEdges(edges.col, edges.x, edges.width, edges.panel, scale * edges.dphi[:, sl])
        out.append(MachBoxSolution(grid, k, float(wu[i]), scale * psi[..., sl], strength[..., sl], eb.types,
                                   area, te))
    return out


def _march(
    grid: BoxGrid,
    C: np.ndarray,
    upwash: np.ndarray,
    eb: _EdgeBoxes,
    wu: np.ndarray,
    panels: list[int] | None,
    direct: bool = False,
) -> tuple[np.ndarray, np.ndarray, TrailingEdges]:
    """March ψ = Σ C·s row by row (ψ = −β/(2dx)·ΔΦ/U); return ψ, strengths and edges (in ψ).

    ``C`` complex (n_k, n_rows, n_span) holds the coefficients of n_k reduced frequencies and
    ``upwash`` (n_rows, n_cols, n_k·n_up) their columns, k by k; ``wu`` (n_k·n_up,) is ω/U [1/m] of
    each column.

    Edge boxes are treated so that the result varies smoothly as an edge moves across the
    lattice instead of jumping when an edge crosses a box centre:

    - a box of one panel cut by its leading edge or a free side edge gets the strength
      s = f·w + (1 − f)·u₀, f its area fraction on the wing and u₀ the upwash that would make ΔΦ
      at its centre 0 (or, inside a wake, the wake's ΔΦ); its ΔΦ is then the area average. A
      supersonic leading edge with an undisturbed flow ahead carries f·w alone (:class:`_EdgeBoxes`);
    - a wing box cut by a trailing edge keeps the strength f·w plus its wake part for the boxes
      downstream, but its own ΔΦ is the point value at its centre (full upwash over the box's
      forward half), from which the trailing-edge value is extrapolated;
    - a box column shared by panels whose edges differ stays one run: each panel's edges inside it
      are edges of their own width, and the part of a box behind another panel's trailing edge
      carries that panel's wake;
    - near a tip, where the chord spans too few boxes for an extrapolation along the column, the
      trailing-edge ΔΦ follows c₀·√t + c₁·t + c₂·t^{3/2} in the distance t from the tip (√t at a
      subsonic edge, ∝ t at a supersonic one), fitted to the columns inboard and averaged over
      the column.
    """
    types, frac, on_wing = eb.types, eb.frac, eb.types == WING
    n_rows, n_cols = types.shape
    n_up = upwash.shape[2]  # all columns of all k
    n_k, _, n_span = C.shape
    n_per = n_up // n_k
    # Mirror-symmetric spanwise convolution by DCTs (half-sample-symmetric strengths, even kernel):
    # a circular convolution of period 2P without wrap-around needs P ≥ 2·n_cols.
    n_fft = sfft.next_fast_len(2 * n_cols, real=True)
    kern = np.zeros((n_k, n_rows, n_fft + 1), complex)
    kern[:, :, :n_span] = C[:, :, : n_fft + 1]
    kf = sfft.dct(kern, type=1, axis=2)[:, :, :n_fft]  # (n_k, n_rows, n_fft)
    kf_rev = np.ascontiguousarray(np.moveaxis(kf, 2, 0)[:, :, ::-1])  # (n_fft, n_k, rows reversed)
    wf = np.zeros((n_fft, n_k, n_rows, n_per), complex)  # spectra of the strength rows
    psi = np.zeros((n_rows, n_cols, n_up), complex)
    strength = np.zeros_like(psi)
    c00 = np.repeat(C[:, 0, 0], n_per)  # (n_up,)
    xc, yc = grid.centres()
    xc, yc = xc[:, 0], yc[0]
    active = set(range(len(grid.panels))) if panels is None else set(panels)
    te_psi = np.zeros((n_cols, n_up), complex)
    te_x = np.zeros(n_cols)
    run_start = np.full(n_cols, -1)
    edges = _EdgeList(grid, types, active, n_up)
    buf = np.zeros((n_fft, n_up), complex)
    cut_le, cut_free, cut_tip, point, cut_te_on, cut_te_off = (
        eb.cut_le, eb.cut_free, eb.cut_tip, eb.point, eb.cut_te_on, eb.cut_te_off)
    behind = np.zeros(n_cols, bool)  # the column has passed a trailing edge: a wake lies ahead
    mix_psi = np.zeros((n_cols, n_up), complex)  # ΔΦ of a wake beside a run that goes on, at its edge
    mix_x = np.full(n_cols, np.nan)
    toeplitz = [_mirrored_toeplitz(c, n_cols) for c in C] if direct else None
    # Rows ahead of the first box that is not idle or holds lifting area (a leading-edge box whose
    # centre is ahead of the edge) hold no strength (a tail solved alone: most of the grid): the
    # march starts there and its sums leave them out (the direct sums, the reference, keep them).
    live_rows = np.flatnonzero(((types != IDLE) | (frac > 0.0)).any(axis=1))
    m0 = 0 if direct else int(live_rows[0]) if live_rows.size else n_rows
    for m in range(m0, n_rows):
        if m > m0 and toeplitz is not None:
            s_prev = np.concatenate([np.einsum("inu,iuc->nc", t[m - m0:0:-1],
                                               strength[m0:m, :, i * n_per:(i + 1) * n_per])
                                     for i, t in enumerate(toeplitz)], axis=1)
        elif m > m0:
            # Σ_{m0≤ν<m} C(m − ν, ·) ⊛ s(ν, ·), all at once in the transformed domain, every k at once.
            k_m = kf_rev[:, :, n_rows - 1 - m + m0 : n_rows - 1]
            acc = np.matmul(k_m[:, :, None, :], wf[:, :, m0:m, :])[:, :, 0, :].reshape(n_fft, n_up)
            s_prev = sfft.idct(acc, type=2, axis=0)[:n_cols]
        else:
            s_prev = np.zeros((n_cols, n_up), complex)
        t_row = types[m]
        row = np.zeros((n_cols, n_up), complex)
        wing = t_row == WING
        row[wing] = frac[m, wing, None] * upwash[m, wing]
        # Trailing edges passed between row m−1 and row m.
        if m > 0:
            ended = np.flatnonzero((types[m - 1] == WING) & ~wing)
            for n, x_t, value in edges.trailing(ended, m - 1, psi, run_start, xc, yc):
                te_psi[n] = value
                te_x[n] = x_t
                behind[n] = True
        starts = wing & ((types[m - 1] != WING) if m > 0 else True)
        run_start[starts] = m
        if m > 0:
            # A surface starting inside a wake (a tail behind a wing) has ΔΦ ≠ 0 at its leading
            # edge: that edge enters the integration by parts with the opposite sign.
            for n in np.flatnonzero(starts & (types[m - 1] == WAKE)).tolist():
                p = grid.panel_of(m, int(n), panels)
                x_l = float(grid.panels[p].x_le(np.array(yc[n])))
                edges.add(int(n), x_l, -_edge_width(grid, p, int(n), active), p,
                          te_psi[n] * np.exp(-1j * wu * (x_l - te_x[n])))
        diaph = t_row == DIAPHRAGM
        row[diaph] = -s_prev[diaph] / c00
        # A supersonic leading edge has undisturbed flow ahead, unless a wake lies there.
        cut = cut_le[m] | cut_tip[m] | (cut_free[m] & behind)
        f = frac[m, cut, None]
        # The off-wing part of the box: diaphragm (ΔΦ = 0) or, behind another surface, its wake.
        off = np.where(behind[cut, None], te_psi[cut] * np.exp(-1j * wu[None, :] * (xc[m] - te_x[cut])[:, None]), 0.0)
        row[cut] = f * upwash[m, cut] + (1.0 - f) * (off - s_prev[cut]) / c00
        sup = cut_free[m] & ~behind
        row[sup] = frac[m, sup, None] * upwash[m, sup]
        wake = t_row == WAKE
        if np.any(wake):
            lag = np.exp(-1j * wu[None, :] * (xc[m] - te_x[wake])[:, None])
            row[wake] = (te_psi[wake] * lag - s_prev[wake]) / c00
            off = cut_te_off[m]
            f = frac[m, off, None]
            row[off] = f * upwash[m, off] + (1.0 - f) * row[off]
        on = cut_te_on[m]
        if np.any(on):
            # The edge value ahead of time: extrapolated from this box's point value and the one ahead.
            point_psi = c00 * upwash[m, on] + s_prev[on]
            cols = np.flatnonzero(on)
            x_te = np.array([grid.panels[grid.panel_of(m, int(n), panels)].x_te(np.array(yc[n])) for n in cols])
            longer = (run_start[cols] < m)[:, None]
            slope = np.where(longer, (point_psi - psi[m - 1, cols]) / grid.dx, 0.0)
            target = point_psi + (x_te - xc[m])[:, None] * slope
            f = frac[m, on, None]
            row[on] = f * upwash[m, on] + (1.0 - f) * (target - s_prev[on]) / c00
        # Beside a run that goes on, the part of a box off its panels is another panel's wake.
        mixed = point[m] & (frac[m] < 1.0) & np.isfinite(mix_x)
        if np.any(mixed):
            f = frac[m, mixed, None]
            lag = np.exp(-1j * wu[None, :] * (xc[m] - mix_x[mixed])[:, None])
            row[mixed] = f * upwash[m, mixed] + (1.0 - f) * (mix_psi[mixed] * lag - s_prev[mixed]) / c00
        psi[m] = c00 * row + s_prev
        pt = point[m]
        psi[m, pt] = c00 * upwash[m, pt] + s_prev[pt]
        for n, q, width, x_t in eb.inner_te.get(m, ()):
            value = psi[m, n] + (x_t - xc[m]) * (psi[m, n] - psi[m - 1, n]) / grid.dx
            edges.add(n, x_t, width, q, value)
            mix_psi[n], mix_x[n] = value, x_t
        for n, q, width, x_l in eb.inner_le.get(m, ()):
            # A panel starting inside the column's run: in front of it ΔΦ is that wake's, or 0.
            ahead = mix_psi[n] * np.exp(-1j * wu * (x_l - mix_x[n])) if np.isfinite(mix_x[n]) else 0.0
            edges.add(n, x_l, -width, q, np.broadcast_to(ahead, (n_up,)))
        strength[m] = row
        buf[:n_cols] = row
        wf[:, :, m, :] = sfft.dct(buf, type=2, axis=0).reshape(n_fft, n_k, n_per)
    # Runs that reach the last row end at their trailing edge inside it.
    edges.trailing(np.flatnonzero(types[-1] == WING), n_rows - 1, psi, run_start, xc, yc)
    # A column near a tip can hold lifting area without a single box centre on the wing.
    for n in np.flatnonzero((frac > 0.0).any(axis=0) & ~on_wing.any(axis=0)).tolist():
        edges.tip_only(int(n), frac[:, n], yc[n])
    return psi, strength, edges.result()


_TIP_RUN = 3.0
"""Chord at a column's centre [box chords] below which its trailing-edge value comes from the tip law."""
_TIP_REFS = 6
"""Inboard columns the tip law is fitted to."""


class _EdgeList:
    """The edge crossings of one march (see :func:`_march` for the tip law)."""

    def __init__(self, grid: BoxGrid, types: np.ndarray, active: set[int], n_up: int):
        self.grid, self.types, self.active, self.n_up = grid, types, active, n_up
        self.col: list[int] = []
        self.x: list[float] = []
        self.width: list[float] = []
        self.panel: list[int] = []
        self.value: list[np.ndarray] = []
        self.long_te: dict[tuple[float, int], tuple[float, np.ndarray]] = {}  # (tip y, column) → (t [m], ψ)

    def add(self, n: int, x: float, width: float, p: int, value: np.ndarray) -> None:
        self.col.append(n)
        self.x.append(x)
        self.width.append(width)
        self.panel.append(p)
        self.value.append(np.array(value, complex))

    def trailing(self, cols, last: int, psi, run_start, xc, yc) -> list[tuple[int, float, np.ndarray]]:
        """Add the trailing edges of the runs in ``cols`` that end in row ``last``, inboard first;
        return (column, edge x, edge value) of each."""
        grid = self.grid
        out = []
        for n in sorted(int(c) for c in cols):
            p = grid.panel_of(last, n, sorted(self.active))
            panel = grid.panels[p]
            x_t = float(panel.x_te(np.array(yc[n])))
            start = int(run_start[n])
            value = _edge_value(psi[:, n], start, last, xc, x_t, panel, yc[n])
            width = _edge_width(grid, p, n, self.active)
            free = not (start > 0 and self.types[start - 1, n] == WAKE)
            if not free and last == start:
                # One box behind a leading edge inside a wake: linear from that edge's value, not 0.
                lead = [i for i in range(len(self.col)) if self.col[i] == n and self.width[i] < 0]
                if lead:
                    x_l, v_l = self.x[lead[-1]], self.value[lead[-1]]
                    if xc[last] - x_l > 0.25 * grid.dx:
                        value = v_l + (x_t - x_l) * (psi[last, n] - v_l) / (xc[last] - x_l)
                    else:
                        value = psi[last, n].copy()
            y_tip = _tip_y(grid, p, self.active)
            t_c = y_tip - yc[n]
            if free and t_c > 0:
                x_le = float(grid.panels[grid.panel_of(start, n, sorted(self.active))].x_le(np.array(yc[n])))
                if x_t - x_le >= _TIP_RUN * grid.dx:
                    self.long_te[(y_tip, n)] = (t_c, value)
                else:
                    tip = self._tip_value(n, y_tip, t_c, width)
                    value = value if tip is None else tip
            self.add(n, x_t, width, p, value)
            out.append((n, x_t, value))
        return out

    def tip_only(self, n: int, frac_col: np.ndarray, y: float) -> None:
        """Add the trailing edge of column n, which has lifting area but no wing box, from the
        tip law (nothing when there are no long columns inboard to fit it to)."""
        grid = self.grid
        m = int(np.argmax(frac_col))
        p = max(self.active, key=lambda q: grid.fraction[m, n, q])
        y_tip = _tip_y(grid, p, self.active)
        t_c = y_tip - y
        width = _edge_width(grid, p, n, self.active)
        value = self._tip_value(n, y_tip, t_c, width) if t_c > 0 and width > 0 else None
        if value is not None:
            self.add(n, float(grid.panels[p].x_te(np.array(y))), width, p, value)

    def _tip_value(self, n: int, y_tip: float, t_c: float, width: float) -> np.ndarray | None:
        """Return the column mean of the tip law fitted to the nearest long columns inboard of n
        under the same tip, or None without three of them close by."""
        refs = [(y_tip, c) for c in range(n - 1, max(n - 3 * _TIP_REFS, 0) - 1, -1)
                if (y_tip, c) in self.long_te][:_TIP_REFS]
        if len(refs) < 3:
            return None
        t = np.array([self.long_te[r][0] for r in refs])
        v = np.array([self.long_te[r][1] for r in refs])  # (n_ref, n_up)
        r = np.sqrt(t)
        coef = np.linalg.lstsq(np.stack([r, t, t * r], axis=1), v, rcond=None)[0]  # (3, n_up)
        # Mean over the lifting part of the column: ∫ c0·t^½ + c1·t + c2·t^3⁄2 dt / width.
        hi = t_c + 0.5 * self.grid.dy
        lo = max(hi - width, 0.0)

        def primitive(x: float) -> np.ndarray:
            return coef[0] * (2.0 / 3.0) * x**1.5 + coef[1] * 0.5 * x * x + coef[2] * 0.4 * x**2.5

        return (primitive(hi) - primitive(lo)) / width

    def result(self) -> TrailingEdges:
        return TrailingEdges(
            np.array(self.col, int),
            np.array(self.x, float),
            np.array(self.width, float),
            np.array(self.panel, int),
            np.array(self.value, complex).reshape(len(self.col), self.n_up),
        )


def _undisturbed_ahead(grid: BoxGrid, panels: list[int] | None) -> np.ndarray:
    """Return True for boxes whose front corner on the outboard side (inboard for a leading edge
    swept forward) sees no panel in its forward Mach cone, bool (n_rows, n_cols)."""
    x_front = grid.x0 + np.arange(grid.n_rows)[:, None] * grid.dx + np.zeros((1, grid.n_cols))
    y_out = (np.arange(grid.n_cols)[None, :] + 1.0) * grid.dy + np.zeros((grid.n_rows, 1))
    clear = grid.upstream_of_all(x_front, y_out, panels)
    forward = [i for i in (range(len(grid.panels)) if panels is None else panels) if grid.panels[i].tan_sweep < 0]
    if forward:
        y_in = y_out - grid.dy
        clear &= grid.upstream_of_all(x_front, y_in, panels)
    return clear


def _tip_y(grid: BoxGrid, p: int, active: set[int]) -> float:
    """Return the outboard tip y [m] of panel p with its cranked continuations."""
    hi = grid.panels[p].y1
    changed = True
    while changed:
        changed = False
        for q in active:
            other = grid.panels[q]
            if q != p and abs(other.y0 - hi) < 1e-9 * max(1.0, hi) and other.y1 > hi:
                hi, changed = other.y1, True
    return hi


@dataclass(frozen=True)
class _EdgeBoxes:
    """Box types, wing fractions and the edge boxes of a grid and panel selection (see :func:`_march`)."""

    types: np.ndarray
    frac: np.ndarray
    cut_le: np.ndarray
    cut_free: np.ndarray
    cut_tip: np.ndarray
    point: np.ndarray
    cut_te_on: np.ndarray
    cut_te_off: np.ndarray
    inner_te: dict
    inner_le: dict


def _edge_boxes(grid: BoxGrid, panels: list[int] | None) -> _EdgeBoxes:
    """Return the :class:`_EdgeBoxes` of a grid and panel selection (computed once per grid)."""
    key = ("edge_boxes", None if panels is None else tuple(panels))
    if key in grid.cache:
        return grid.cache[key]
    types = grid.box_types(panels)
    frac = grid.wing_fraction(panels)
    on_wing = types == WING
    # Edge boxes of one panel only: where two panels share a box (a strip beside a wing, a crank)
    # the box keeps its plain treatment.
    partial = (frac > 0.0) & (frac < 1.0) & (grid.panels_in_box(panels) == 1)
    cut_le = partial & grid.edge_cut(panels)
    # A supersonic leading edge with nothing upstream disturbing the flow ahead of it (not so near
    # a crank behind a subsonic edge, nor behind another surface): the off-wing part carries nothing.
    cut_free = cut_le & ~grid.edge_cut(panels, subsonic=True) & _undisturbed_ahead(grid, panels)
    cut_le &= ~cut_free
    # Boxes cut by a free side edge: the off-wing part is diaphragm; ΔΦ the point value on the wing part.
    cut_tip = on_wing & partial & grid.side_edge_cut(panels) & ~cut_le & ~cut_free
    point = on_wing & ~cut_le & ~cut_free
    # Boxes cut by a trailing edge: the off-wing part is wake, ΔΦ there the edge value.
    cut_te = partial & grid.edge_cut(panels, edge="trailing") & ~cut_le & ~cut_free & ~cut_tip
    active = set(range(len(grid.panels))) if panels is None else set(panels)
    eb = _EdgeBoxes(types, frac, cut_le, cut_free, cut_tip, point, cut_te & on_wing, cut_te & (types == WAKE),
                    _inner_edges(grid, active, on_wing, "trailing"), _inner_edges(grid, active, on_wing, "leading"))
    for a in (types, frac, cut_le, cut_free, cut_tip, point, eb.cut_te_on, eb.cut_te_off):
        a.setflags(write=False)
    grid.cache[key] = eb
    return eb


def _mirrored_toeplitz(C: np.ndarray, n_cols: int) -> np.ndarray:
    """Return T[i, n, μ] = C(i, |n − μ|) + C(i, n + μ + 1): box μ and its mirror image acting on n."""
    n_rows, n_span = C.shape
    pad = np.zeros((n_rows, 2 * n_cols + 1), C.dtype)
    pad[:, : min(n_span, 2 * n_cols + 1)] = C[:, : 2 * n_cols + 1]
    n = np.arange(n_cols)
    return pad[:, np.abs(n[:, None] - n[None, :])] + pad[:, n[:, None] + n[None, :] + 1]


def _edge_value(col_psi, start, last, xc, x_t, panel, y) -> np.ndarray:
    """Extrapolate ψ along a column from the last wing-box centres to the trailing edge x_t.

    Linear through the last two centres; a run of one box is linear from ψ = 0 at its leading
    edge when that edge is well ahead of the centre, else constant.
    """
    dist = x_t - xc[last]
    if last - start >= 1:
        slope = (col_psi[last] - col_psi[last - 1]) / (xc[last] - xc[last - 1])
        return col_psi[last] + dist * slope
    lead = xc[last] - float(panel.x_le(np.array(y)))
    dx = xc[1] - xc[0] if len(xc) > 1 else 1.0
    if lead >= 0.25 * dx:
        return col_psi[last] * (1.0 + dist / lead)
    return col_psi[last].copy()


def _edge_width(grid: BoxGrid, p: int, n: int, active: set[int]) -> float:
    """Return the spanwise width [m] of panel p's trailing edge in column n (tips may cut it)."""
    y0, y1 = n * grid.dy, (n + 1) * grid.dy
    panel = grid.panels[p]
    hi, lo = panel.y1, panel.y0
    for q in active:
        other = grid.panels[q]
        if q != p and abs(other.y0 - hi) < 1e-9 * max(1.0, hi) and other.y1 > hi and _same_te(panel, other, hi):
            hi = other.y1  # a cranked continuation: the edge goes on
    for q in active:
        other = grid.panels[q]
        if q != p and abs(other.y1 - lo) < 1e-9 * max(1.0, lo) and other.y0 < lo and _same_te(panel, other, lo):
            lo = other.y0
    return max(0.0, min(y1, hi) - max(y0, lo))


def _same_te(a, b, y: float) -> bool:
    """Return True when panels a and b have the same trailing-edge x at their shared side y."""
    xa, xb = float(a.x_te(np.array(y))), float(b.x_te(np.array(y)))
    return abs(xa - xb) <= 1e-6 * max(1.0, abs(xa))


def _inner_edges(grid: BoxGrid, active: set[int], on_wing: np.ndarray, edge: str) -> dict:
    """Return {row: [(col, panel, width [m], edge x [m])]} for the trailing (or leading) edges of
    panels that end (or start) inside a box column whose run of wing boxes goes on across them (a
    strip beside a wing, a wing ending beside it), in the row whose box holds the edge."""
    out: dict = {}
    xe = grid.x0 + np.arange(grid.n_rows + 1) * grid.dx
    for q in sorted(active):
        panel = grid.panels[q]
        for n in range(grid.n_cols):
            lo, hi = max(n * grid.dy, panel.y0), min((n + 1) * grid.dy, panel.y1)
            if hi - lo <= 1e-9 * grid.dy:
                continue
            y_mid = 0.5 * (lo + hi)
            x_e = float((panel.x_te if edge == "trailing" else panel.x_le)(np.array(y_mid)))
            m = int(np.searchsorted(xe, x_e) - 1)
            if 0 < m < grid.n_rows - 1 and on_wing[m - 1, n] and on_wing[m, n] and on_wing[m + 1, n]:
                out.setdefault(m, []).append((n, q, hi - lo, x_e))
    return out
