"""Generalized aerodynamic forces Q_hj(k) and Q_hg(k) on the modes (seed eqs. 1, 2, 5, 6, 10–15).

Normalisation (seed eq. 16): a column j is per unit a_j/b_ref (a_j the generalized coordinate
[m], b_ref = c_ref/2), the gust column per unit W_g/U, a control column per rad of deflection δ
(positive trailing edge down; as a mode, δ = a/b_ref with shape φ_δ/b_ref, :mod:`machgust.aero.controls`).
Rows are the generalized forces

    Q_hj = q ∬ φ_h ΔCp_j dA   [N]   (both halves),

positive when they do positive work on mode h, obtained by integrating ΔΦ by parts (seed eq. 12:
no x-derivative of ΔΦ; trailing-edge terms included). Motions of mode j give the normalwash
w/U = b_ref ∂φ_j/∂x + i k φ_j per unit a_j/b_ref (seed eq. 5); the gust
w_g = W_g exp(iω(t − x/U) + iΩa) gives w/U = −exp(−i k x/b_ref + iΩa) per unit W_g/U (seed eqs.
1 and 6, Ωa the reference phase angle).

The seed paper writes eq. (16) as b_r M_i (ω² − (1 + i g_i) ω_i²) a_i/b_r = Q a/b_r + Q_g W_g/U,
i.e. with the opposite sign of its Q; here the equations of motion read
(−ω² M + (1 + i g) K)·a/b_ref·b_ref = Q·a/b_ref + Q_g·W_g/U (see :mod:`machgust.response.frequency`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from machgust.aero.coefficients import AeroSetup, ForceIntegrals, force_integrals
from machgust.aero.controls import ControlLike
from machgust.errors import InputError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GAF:
    """Generalized aerodynamic forces on a modal model.

    Attributes
    ----------
    k : float (n_k,) reduced frequencies ω·b_ref/U.
    q_modes : complex (n_k, n_h, n_h) — Q_hj [N per unit a_j/b_ref].
    q_gust : complex (n_k, n_h) — Q_hg [N per unit W_g/U], phase referenced to x = 0 (plus Ωa).
    b_ref_m, q_pa, velocity_mps : reference length [m], dynamic pressure [Pa], airspeed [m/s].
    names : mode names.
    phase_rad : the reference phase angle Ωa [rad].
    controls : control-surface names, one per control c (empty without controls).
    q_controls : complex (n_k, n_h, n_c) — Q_hδ [N per rad], the generalized force on mode h of a
        deflection of control c.
    hinge_modes, hinge_controls, hinge_gust : complex (n_k, n_c, n_h), (n_k, n_c, n_c), (n_k, n_c) —
        hinge moments H = q∬φ_δ ΔCp dA [N·m] (both halves, positive trailing edge down) of each
        control per unit a_j/b_ref, per rad of each deflection and per unit W_g/U.
    """

    k: np.ndarray
    q_modes: np.ndarray
    q_gust: np.ndarray
    b_ref_m: float
    q_pa: float
    velocity_mps: float
    names: tuple[str, ...]
    phase_rad: float = 0.0
    solutions: tuple | None = None
    """Working-grid Mach-box solutions per k (each a tuple of group solutions; columns = modes, the
    gust, then the controls), kept on request."""
    integrals: ForceIntegrals | None = None
    """The force integrals behind the GAFs, kept with the solutions, for station loads converged
    like the GAFs (:func:`machgust.aero.coefficients.box_force_integrals`)."""
    controls: tuple[str, ...] = ()
    q_controls: np.ndarray | None = None
    hinge_modes: np.ndarray | None = None
    hinge_controls: np.ndarray | None = None
    hinge_gust: np.ndarray | None = None


def modal_shapes(shapes: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]):
    """Adapt ``model.shapes(points (n, 2)) -> (φ, ∂φ/∂x)`` to the (x, y) grid form of aero."""

    seen: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # every k asks for the same points

    def at(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x = np.asarray(x, float)
        y = np.broadcast_to(np.asarray(y, float), x.shape)
        for xs, ys, value in seen:
            if xs.shape == x.shape and np.array_equal(xs, x) and np.array_equal(ys, y):
                return value
        value = _evaluate(x, y)
        seen.append((x.copy(), np.array(y), value))
        del seen[:-4]
        return value

    def _evaluate(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        pts = np.column_stack([x.ravel(), y.ravel()])
        phi, slope = shapes(pts)
        phi = np.asarray(phi, float).reshape((-1,) + x.shape)
        slope = np.asarray(slope, float).reshape((-1,) + x.shape)
        if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(slope))):
            raise InputError("mode shapes: NaN or inf at box centres (check the modal model)")
        return np.stack([phi, slope])

    return at


def generalized_forces(
    setup: AeroSetup,
    model,
    k: Sequence[float] | np.ndarray,
    *,
    q_pa: float,
    velocity_mps: float,
    phase_rad: float = 0.0,
    controls: Sequence[ControlLike] = (),
    keep_solutions: bool = False,
    progress: Callable[[int], None] | None = None,
) -> GAF:
    """Return Q_hj(k) and Q_hg(k) for ``model`` (anything with ``shapes(points)`` and ``names``), and
    with ``controls`` (:class:`~machgust.scenario.controls.ControlSurface`) their columns Q_hδ(k) and
    hinge moments.

    One multi-column Mach-box solve per k for all modes, the gust and the controls.
    """
    b = setup.b_ref_m
    shapes = modal_shapes(model.shapes)

    def upwash(x: np.ndarray, y: np.ndarray, wu: float) -> np.ndarray:
        sh = shapes(x, y)
        kk = wu * b
        modes = b * sh[1] + 1j * kk * sh[0]  # seed eq. (5): elastic slope + ik·deflection
        gust = -np.exp(-1j * wu * np.asarray(x) + 1j * phase_rad)  # seed eqs. (1), (6)
        return np.concatenate([np.moveaxis(modes, 0, -1), gust[..., None]], axis=-1)

    f = force_integrals(setup, k, upwash, shapes, deflections=controls, hinges=controls,
                        keep_solutions=keep_solutions, progress=progress)
    q = q_pa * f.total
    n_h = len(model.names)
    return GAF(f.k, q[:, :n_h, :n_h], q[:, :n_h, n_h], b, float(q_pa), float(velocity_mps), tuple(model.names),
               float(phase_rad), f.solutions, f if keep_solutions else None, tuple(c.name for c in controls),
               q[:, :n_h, n_h + 1:], q[:, n_h:, :n_h], q[:, n_h:, n_h + 1:], q[:, n_h:, n_h])


#: The GAF tables of ``psd`` and the time model end at this multiple of the highest natural frequency
#: unless ``[aero].max_frequency_hz`` says otherwise: there the variance left beyond the table is
#: below 0.5 % of every output's (``rms_tail_rel``) on the shipped scenarios, where twice the highest
#: natural frequency left up to 1 % in the frequency domain and let the time model extrapolate its
#: rational fit over a fifth of some loads' variance.
BAND_FACTOR = 4.0

#: Reduced frequencies of the default table (denser at low k, :func:`default_k`).
BAND_POINTS = 60


def band_top_hz(max_freq_hz: float, max_frequency_hz: float | None = None) -> float:
    """Return the top of the GAF tables [Hz]: ``max_frequency_hz`` ([aero].max_frequency_hz) when given,
    else :data:`BAND_FACTOR` × the highest natural frequency ``max_freq_hz``."""
    return float(max_frequency_hz) if max_frequency_hz is not None else BAND_FACTOR * float(max_freq_hz)


def default_k(max_freq_hz: float, b_ref_m: float, velocity_mps: float, n: int = BAND_POINTS,
              max_frequency_hz: float | None = None) -> np.ndarray:
    """Return a reduced-frequency grid from 0 to :func:`band_top_hz` (at least k = 1), denser at low k
    where gust spectra carry their energy."""
    top = band_top_hz(max_freq_hz, max_frequency_hz)
    k_top = max(1.0, 2.0 * np.pi * top * b_ref_m / velocity_mps)
    return k_top * np.linspace(0.0, 1.0, n) ** 1.5


#: The box method holds while the wavelength exceeds about this many box chords (seed paper).
BOX_CHORDS_PER_WAVELENGTH = 4.0


def warn_box_band(setup: AeroSetup, k_top: float, b_ref_m: float) -> None:
    """Log a warning when the shortest wavelength of a table ending at ``k_top`` (2π b_ref/k_top) is
    under :data:`BOX_CHORDS_PER_WAVELENGTH` box chords of the working grid."""
    wavelength = 2.0 * np.pi * b_ref_m / max(k_top, 1e-300)
    if wavelength < BOX_CHORDS_PER_WAVELENGTH * setup.grid.dx:
        log.warning("aero: the table's shortest wavelength, %.3g m, is under %g box chords (%.3g m each); the box "
                    "method needs more: raise [aero].chordwise_boxes or lower [aero].max_frequency_hz",
                    wavelength, BOX_CHORDS_PER_WAVELENGTH, setup.grid.dx)


@dataclass(frozen=True)
class RigidModes:
    """Plunge and pitch about ``x_ref_m`` only — the modal model of a scenario without [structure]."""

    x_ref_m: float
    b_ref_m: float
    names: tuple[str, ...] = ("plunge", "pitch")

    def shapes(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = np.asarray(points, float)
        phi = np.stack([np.ones(len(p)), -(p[:, 0] - self.x_ref_m) / self.b_ref_m])
        slope = np.stack([np.zeros(len(p)), np.full(len(p), -1.0 / self.b_ref_m)])
        return phi, slope


def gust_excitation(setup: AeroSetup, k: Sequence[float] | np.ndarray, phases_rad: Sequence[float] | np.ndarray,
                    x_ref_m: float,
                    *, keep_solutions: bool = False):
    """Return the total gust excitation force (lift) ∬ ΔCp dA [m²] per unit W_g/U, complex
    (n_k, n_phase), for gusts with reference phase angles Ωa (each a separate upwash column, so
    the rotation by e^{iΩa} is computed, not assumed), and the force integrals themselves."""
    phases = np.asarray(phases_rad, float)

    def upwash(x, y, wu):
        base = -np.exp(-1j * wu * np.asarray(x))
        return base[..., None] * np.exp(1j * phases)

    def shapes(x, y):
        x = np.asarray(x, float)
        return np.stack([np.ones((1,) + x.shape), np.zeros((1,) + x.shape)])

    f = force_integrals(setup, k, upwash, shapes, keep_solutions=keep_solutions)
    return f.total[:, 0, :], f
