"""State-space aeroelastic model: modal structure + rationally approximated aerodynamics + gust zones.

The aerodynamic table (:mod:`machgust.aero.table`) has one gust column per chordwise zone, fed in time
with the gust w_g(t − x_z/U) at the zone's reference x_z (frozen turbulence).

Aerodynamics (rows: the n_h generalized forces and the aerodynamic part of every load output;
columns: the n_h modes per unit a/b_ref and the zones per unit w_z/U) are fitted by
:mod:`machgust.timedomain.rfa` with A1 = A2 = 0 on the zone columns (the gust's rate is never needed), and
realised with lag states ξ driven by the modal rates and (rate-free form) by the zone gusts:

    ξ' = A_lag ξ + B_m ȧ/b + A_lag B_g w/U,  f = D0 u + D1 u̇_m + D2 ü_m + C ξ + C B_g w/U,

By default (``gust="taps"``, :data:`GUST_FITS`) the zone columns are not fitted: every row's gust part is
a tap line through a low-pass (:mod:`machgust.timedomain.gust_taps`), appended to the realisation as
columns after the modes (the taps, per unit w/U) and low-pass states after the lag states, in the same
rate-free form with no feed-through; the model's gust inputs are then the taps.

Structure: M ä + C_s ȧ + K a = f_h, with the hysteretic damping g_i replaced by the viscous
c_i = g_i ω_i M_i (equal at resonance). States: [a (n_h), ȧ (n_h), ξ (n_lag)]; ä is eliminated
through (M − D2_hh/b).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from machgust.aero.table import AeroTable
from machgust.errors import InputError, ModelError
from machgust.response.frequency import G0_MPS2
from machgust.response.loads import default_pilot_x_m, inertial_rows
from machgust.timedomain import rfa
from machgust.timedomain import rfa_statespace as rfa_time
from machgust.timedomain.discrete import DiscreteModel
from machgust.timedomain.gust_taps import TapLine

#: Lag roots of the time model's Roger fits (each row group): with gust columns that fall off
#: beyond the table (``proper``) and lags kept apart, 8 reach 1 % of every element's max on the
#: shipped scenarios where 6 reached 4–6 %.
DEFAULT_LAGS = 8

#: Optimised Roger lags of the time model stay at least 1.3× apart: clustered lags make nearly
#: collinear terms whose large, opposite coefficients cancel (a realisation whose rounding, and the
#: stationary covariance of its states, lose many digits).
LAG_OPTIONS = rfa.FitOptions(min_lag_ratio=1.3)


#: :func:`transfer_matrix` takes the eigen route when it reproduces the direct solve at a few of the
#: frequencies within this, relative to each output's peak.
EIGEN_FRF_CHECK = 1e-9


def _direct_transfer(a, b, c, d, omega, weights):
    eye = np.eye(a.shape[0])
    out = np.empty((omega.size, c.shape[0], b.shape[1] if weights is None else 1), complex)
    for i, w in enumerate(omega):
        h = c @ np.linalg.solve(1j * w * eye - a, b) + d
        out[i] = h if weights is None else (h @ weights[i])[:, None]
    return out


def transfer_matrix(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, omega: np.ndarray,
                    weights: np.ndarray | None = None) -> np.ndarray:
    """Return C (iωI − A)⁻¹ B + D, complex (n_ω, n_y, n_u), or with ``weights`` (n_ω, n_u) its product
    with them per frequency (n_ω, n_y, 1): the zone delays of a gust.

    On long grids through the eigen-decomposition of the balanced A, (CV) diag(1/(iω − λ)) (V⁻¹B), a
    few operations per frequency instead of a solve; used only when it reproduces the direct solve at
    four spread frequencies and at each output's peak within :data:`EIGEN_FRF_CHECK` of that output's
    peak, else (and on short grids) the direct solve at every frequency."""
    from scipy.linalg import matrix_balance

    omega = np.asarray(omega, float)
    if omega.size <= 16 or b.shape[1] == 0:
        return _direct_transfer(a, b, c, d, omega, weights)
    a_bal, (scale, _) = matrix_balance(a, permute=False, separate=True)
    lam, v = np.linalg.eig(a_bal)
    cv = (c * scale[None, :]) @ v
    wb = np.linalg.solve(v, b / scale[:, None])
    resolvent = 1.0 / (1j * omega[:, None] - lam[None, :])  # (n_ω, n_x)
    if weights is None:
        fast = np.einsum("yx,wx,xu->wyu", cv, resolvent, wb) + d[None]
    else:
        drive = (weights @ wb.T) * resolvent  # (n_ω, n_x)
        fast = (drive @ cv.T + weights @ d.T)[:, :, None]
    if not np.all(np.isfinite(fast)):
        return _direct_transfer(a, b, c, d, omega, weights)
    mag = np.abs(fast).max(axis=2)  # (n_ω, n_y)
    pick = np.unique(np.r_[np.linspace(0, omega.size - 1, 4).astype(int), mag.argmax(axis=0)])
    ref = _direct_transfer(a, b, c, d, omega[pick], None if weights is None else weights[pick])
    peak = np.abs(ref).max(axis=(0, 2))  # each output's peak, where the eigen route puts it
    if np.all(np.abs(fast[pick] - ref).max(axis=(0, 2)) <= EIGEN_FRF_CHECK * peak):
        return fast
    return _direct_transfer(a, b, c, d, omega, weights)


@dataclass(frozen=True)
class StateSpaceModel:
    """Continuous aeroelastic model x' = A x + B u, y = C x + D u; u = zone gusts w_z [m/s].

    ``zone_delays_s`` (n_zones,): each zone input is w_g(t − delay). ``fit`` is the RFA used.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    state_names: tuple[str, ...]
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    zone_delays_s: np.ndarray
    velocity_mps: float
    fit: rfa.RogerFit | rfa.MinimumStateFit | rfa.RowwiseRogerFit
    table: AeroTable
    aero: FittedAero | None = None
    controls: tuple[str, ...] = ()
    """Control names: the inputs after the zones are their commands ``delta_<name>_cmd_rad`` [rad]."""

    @property
    def n_zones(self) -> int:
        return int(self.zone_delays_s.size)

    @property
    def extra_inputs(self) -> tuple[tuple[str, str], ...]:
        """(name, unit) of the inputs after the zones (the control commands)."""
        return tuple((f"delta_{n}_cmd_rad", "rad") for n in self.controls)

    def frequency_response(self, omega: np.ndarray) -> np.ndarray:
        """Return outputs per unit gust at x = 0, complex (n_ω, n_y), delays included (see
        :func:`transfer_matrix`)."""
        omega = np.asarray(omega, float)
        n_z = self.n_zones
        delay = np.exp(-1j * omega[:, None] * self.zone_delays_s[None, :])  # (n_ω, n_z)
        return transfer_matrix(self.a, self.b[:, :n_z], self.c, self.d[:, :n_z], omega, delay)[:, :, 0]

    def input_response(self, omega: np.ndarray) -> np.ndarray:
        """Return outputs per unit of each input after the zones (the control commands [rad]),
        complex (n_ω, n_y, n_extra), at circular frequencies ``omega`` [rad/s]."""
        n_z = self.n_zones
        return transfer_matrix(self.a, self.b[:, n_z:], self.c, self.d[:, n_z:], np.asarray(omega, float))

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.a)

    def to_control(self):
        """Return a ``control.StateSpace`` with named states, inputs (``w_zone_<i>_mps``) and outputs."""
        import control

        inputs = [f"w_zone_{i + 1}_mps" for i in range(self.n_zones)]
        inputs += [n for n, _ in self.extra_inputs] or [f"u_{i + 1}" for i in range(self.b.shape[1] - self.n_zones)]
        return control.ss(self.a, self.b, self.c, self.d, states=list(self.state_names), inputs=inputs,
                          outputs=list(self.output_names), name="machgust_aeroelastic")

    def is_stable(self) -> bool:
        return bool(np.all(self.poles().real < 0.0))


@dataclass(frozen=True)
class FittedAero:
    """The fitted aerodynamics in dimensional time-domain form (rows and columns as in AeroTable):
    f = (D0 u + D1 u̇ + D2 ü) + C ξ, ξ' = A ξ + B u̇ with u = [a/b_ref, w_z/U] (zones rate-free)."""

    d0: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    c_lag: np.ndarray
    a_lag: np.ndarray
    b_lag: np.ndarray
    fit: rfa.RogerFit | rfa.MinimumStateFit | rfa.RowwiseRogerFit
    hinge_fit: rfa.RogerFit | None = None
    """The Roger fit of the hinge-moment rows (None without controls)."""
    taps: TapLine | None = None
    """The gust columns' tap line (None: the columns after the modes are the table's zones)."""

    def lag_state_names(self) -> list[str]:
        """Names of the lag states: ``lag_<i>`` of the rational fit, then per table row r the tap line's
        low-pass states ``gust_lpf_<r>``, ``gust_lpfdot_<r>`` (1-based)."""
        n_s = 0 if self.taps is None else 2 * self.taps.h.shape[0]
        names = [f"lag_{i + 1}" for i in range(self.a_lag.shape[0] - n_s)]
        for r in range(n_s // 2):
            names += [f"gust_lpf_{r + 1}", f"gust_lpfdot_{r + 1}"]
        return names

    def n_gust(self, table: AeroTable) -> int:
        """The gust inputs of the realisation: its taps, or the table's zones."""
        return self.taps.n_taps if self.taps is not None else table.n_zones

    def gust_delays_s(self, table: AeroTable, velocity_mps: float) -> np.ndarray:
        """Each gust input's delay behind the gust at x = 0 [s]."""
        return self.taps.delays_s.copy() if self.taps is not None else table.zones.delays_s(velocity_mps)

    def table_transfer(self, table: AeroTable, k: np.ndarray, b_ref_m: float, velocity_mps: float) -> np.ndarray:
        """Return the realisation at reduced frequencies ``k`` in the table's layout, complex
        (n_k, n_rows, n_cols) (rows and columns of ``table.q``; zones rate-free, as assembled). With a tap
        line, its whole gust transfer is put in the first zone's column (undone by that zone's delay), so
        that the zones summed with their delays give it and the other zone columns are zero."""
        tau = b_ref_m / velocity_mps
        k = np.asarray(k, float)
        q = rfa_time.aero_transfer(rfa_time.AeroStateSpace(self.a_lag, self.b_lag, self.c_lag, self.d0, self.d1,
                                                           self.d2), 1j * k / tau)
        if self.taps is None:
            return q
        n_h, n_t = table.n_modes, self.taps.n_taps
        omega = k / tau
        out = np.zeros((k.size, *table.q.shape[1:]), complex)
        out[:, :, :n_h] = q[:, :, :n_h]
        out[:, :, table.control_columns] = q[:, :, n_h + n_t :]
        gust = np.einsum("krt,kt->kr", q[:, :, n_h : n_h + n_t],
                         np.exp(-1j * omega[:, None] * self.taps.delays_s[None, :]))
        tau_1 = table.zones.delays_s(velocity_mps)[0]
        out[:, :, n_h] = gust * np.exp(1j * omega * tau_1)[:, None]
        return out


GUST_FITS = ("taps", "zones")
"""How the time model carries the gust columns: ``taps`` — every row's gust part on a tap line through a
low-pass (:mod:`machgust.timedomain.gust_taps`), the rational fit of the motion and control columns only;
``zones`` — the table's zones fitted with the modes (rate-free lag terms that extrapolate beyond the table)."""


def require_gust_fit(gust: str) -> None:
    """Raise the one-line error of an unknown ``--gust-fit`` (not one of :data:`GUST_FITS`)."""
    if gust not in GUST_FITS:
        raise InputError(f"--gust-fit: {gust!r} is not one of {', '.join(GUST_FITS)}")


def fit_aero(table: AeroTable, *, b_ref_m: float, velocity_mps: float, method: str = "roger",
             n_lags: int = DEFAULT_LAGS, gust: str = "taps") -> FittedAero:
    """Return the rational fit of ``table`` in time-domain form (see the module docstring).

    With controls, the modes (and zones) of the mode and load rows are fitted exactly as without them,
    the control columns at those lags, and the hinge rows as a row group of their own
    (:mod:`machgust.timedomain.controls`). ``gust``: one of :data:`GUST_FITS`; with ``taps`` the
    realisation's columns are [modes, taps, controls] and its lag states end with the low-pass states."""
    require_gust_fit(gust)
    taps = gust == "taps"
    n_h, n_z = table.n_modes, table.zones.x_ref_m.size
    n_c, n_rows = table.n_controls, n_h + len(table.load_names)
    n_g = 0 if taps else n_z  # fitted gust columns
    q = table.q[:, :n_rows, : n_h + n_g]
    scale_rows = np.abs(q).max(axis=(0, 2))
    scale_rows[scale_rows == 0] = 1.0
    qn = q / scale_rows[None, :, None]
    zone_cols = np.r_[np.zeros(n_h, bool), np.ones(n_g, bool)]
    # Roger rows are independent given the lags: the generalized forces and the load rows each get
    # their own optimised lags (same state count as one shared set).
    groups = ([np.arange(n_h), np.arange(n_h, q.shape[1])] if method in ("roger", "roger-minimax")
              else [np.arange(q.shape[1])])
    fits, parts = [], []
    for rows in groups:
        if rows.size == 0:
            continue
        # roger-minimax: the generalized forces row by row (near-minimax, own lags); the load rows by
        # least squares (they feed no dynamics).
        how = "roger" if method == "roger-minimax" and rows[0] >= n_h else method
        # Gust columns that fall off beyond the table go with the default Roger fit; the minimax rows
        # keep their feed-through, and their load rows too, so that loads and forces stay consistent.
        fit, part = _fit_rows(qn[:, rows], table.k, zone_cols, how, n_lags, b_ref_m, velocity_mps,
                              proper=method == "roger")
        fits.append(fit)
        parts.append((rows, part))
    aero = _stack_rows(parts, q.shape[1], q.shape[2])
    hinge_fit = None
    if n_c:
        from machgust.timedomain.controls import fit_control_columns

        qc = table.q[:, :n_rows, table.control_columns] / scale_rows[None, :, None]
        aero = fit_control_columns(aero, qc, table.k, b_ref_m, velocity_mps)
        cols = np.r_[np.arange(n_h + n_g), np.arange(table.control_columns.start, table.control_columns.stop)]
        hinge = table.q[:, table.hinge_rows][:, :, cols]
        scale_h = np.abs(hinge).max(axis=(0, 2))
        scale_h[scale_h == 0] = 1.0
        all_zone_cols = np.r_[zone_cols, np.zeros(n_c, bool)]
        hinge_fit, hpart = _fit_rows(hinge / scale_h[None, :, None], table.k, all_zone_cols, "roger", n_lags,
                                     b_ref_m, velocity_mps)
        aero = _stack_rows([(np.arange(n_rows), aero), (np.arange(n_rows, table.q.shape[1]), hpart)],
                           table.q.shape[1], n_h + n_g + n_c)
        scale_rows = np.r_[scale_rows, scale_h]
    s = scale_rows[:, None]
    d0, d1, d2, c_lag, a_lag, b_lag = aero.d0 * s, aero.d1 * s, aero.d2 * s, aero.c_lag * s, aero.a_lag, aero.b_lag
    line = None
    if taps:
        from machgust.timedomain.gust_taps import fit_tap_line

        line = fit_tap_line(table, b_ref_m=b_ref_m, velocity_mps=velocity_mps)
        d0, d1, d2, c_lag, a_lag, b_lag = _with_tap_line(d0, d1, d2, c_lag, a_lag, b_lag, line, n_h, velocity_mps)
    return FittedAero(d0, d1, d2, c_lag, a_lag, b_lag, fits[0], hinge_fit, line)


def _with_tap_line(d0, d1, d2, c_lag, a_lag, b_lag, line, n_h: int, velocity_mps: float):
    """Return the realisation's matrices with the tap columns inserted after the modes and the low-pass
    states appended after the lag states (:meth:`~machgust.timedomain.gust_taps.TapLine.lag_form`)."""
    la, lb, lc, ld0 = line.lag_form(velocity_mps)
    n_rows, n_t = ld0.shape
    n_l, n_s = a_lag.shape[0], la.shape[0]

    def cols(m, taps):
        return np.hstack([m[:, :n_h], taps, m[:, n_h:]])

    zeros = np.zeros((n_rows, n_t))
    a = np.zeros((n_l + n_s, n_l + n_s))
    a[:n_l, :n_l], a[n_l:, n_l:] = a_lag, la
    b = np.vstack([cols(b_lag, np.zeros((n_l, n_t))), cols(np.zeros((n_s, b_lag.shape[1])), lb)])
    return cols(d0, ld0), cols(d1, zeros), cols(d2, zeros), np.hstack([c_lag, lc]), a, b


def zones_summed(m: np.ndarray, k: np.ndarray, x_ref_m: np.ndarray, b_ref_m: float, zones: slice) -> np.ndarray:
    """Return ``m`` (complex (n_k, n_rows, n_cols), columns as an :class:`AeroTable`'s) with its zone columns
    ``zones`` replaced by one gust column Σ_z m_z(k) e^{−ik x_z/b} (zones with their delays, as the time model
    applies them), in their place: (n_k, n_rows, n_cols − n_z + 1)."""
    phase = np.exp(-1j * np.asarray(k)[:, None] * np.asarray(x_ref_m)[None, :] / b_ref_m)
    gust = np.einsum("krz,kz->kr", m[:, :, zones], phase)
    return np.concatenate([m[:, :, : zones.start], gust[:, :, None], m[:, :, zones.stop :]], axis=2)


def gaf_element_errors(q: np.ndarray, q_fit: np.ndarray, k: np.ndarray, x_ref_m: np.ndarray, b_ref_m: float,
                       n_h: int) -> np.ndarray:
    """Return the fit error of each element of the aircraft's GAF matrix [Q_hj | Q_hg], float (n_h, n_h + 1).

    ``q``, ``q_fit``: complex (n_k, n_h, n_h + n_z), the generalized-force rows of an
    :class:`AeroTable` and their fit. Mode columns as they are; the gust column Q_hg(k) =
    Σ_z Q_hz(k) e^{−ik x_z/b} (:func:`zones_summed`) on both sides. Each error is
    max_k |fit − Q| / max_k |Q| of that element.
    """
    zones = slice(n_h, q.shape[2])
    exact, fitted = (zones_summed(m, k, x_ref_m, b_ref_m, zones) for m in (q, q_fit))
    scale = np.abs(exact).max(axis=0)
    return np.abs(fitted - exact).max(axis=0) / np.where(scale > 0, scale, 1.0)


def build_state_space(model, table: AeroTable, *, b_ref_m: float, velocity_mps: float, method: str = "roger",
                      n_lags: int = DEFAULT_LAGS, pilot_x_m: float | None = None,
                      controls: Sequence = (), gust: str = "taps") -> StateSpaceModel:
    """Fit ``table`` and assemble the continuous free-flying model (see the module docstring);
    ``controls``: the table's :class:`~machgust.scenario.controls.ControlSurface` entries (their actuators);
    ``gust``: how the gust columns are carried (:data:`GUST_FITS`)."""
    fa = fit_aero(table, b_ref_m=b_ref_m, velocity_mps=velocity_mps, method=method, n_lags=n_lags, gust=gust)
    return assemble_free(model, table, fa, b_ref_m=b_ref_m, velocity_mps=velocity_mps, pilot_x_m=pilot_x_m,
                         controls=controls)


def assemble_free(model, table: AeroTable, fa: FittedAero, *, b_ref_m: float, velocity_mps: float,
                  pilot_x_m: float | None = None, controls: Sequence = ()) -> StateSpaceModel:
    """Return the free-flying model: every mode (rigid plunge and pitch too) is a state; with controls
    also each actuator's [δ, δ̇], the commands as inputs after the zones
    (:func:`machgust.timedomain.controls.add_controls`)."""
    n_h, n_z = table.n_modes, fa.n_gust(table)
    fit = fa.fit
    d0, d1, d2, c_lag, a_lag, b_lag = fa.d0, fa.d1, fa.d2, fa.c_lag, fa.a_lag, fa.b_lag
    b, u = b_ref_m, velocity_mps
    zc = slice(n_h, n_h + n_z)
    bm, bg = b_lag[:, :n_h], b_lag[:, zc]
    n_l = a_lag.shape[0]
    mass = np.diag(model.gen_mass)
    stiff = np.diag(model.gen_mass * model.omega_rad_s**2)
    damp = np.diag(model.damping_g * model.omega_rad_s * model.gen_mass)
    h = slice(0, n_h)
    # ä = M̃⁻¹ (Ka a + Ca ȧ + Cξ ξ + Gw w)
    m_eff = mass - d2[h, :n_h] / b
    k_a = -stiff + d0[h, :n_h] / b
    c_a = -damp + d1[h, :n_h] / b
    c_x = c_lag[h]
    g_w = (d0[h, zc] + c_lag[h] @ bg) / u
    inv = np.linalg.inv(m_eff)
    acc = inv @ np.hstack([k_a, c_a, c_x])  # (n_h, 2 n_h + n_l) ä per state
    acc_w = inv @ g_w  # (n_h, n_z)
    n_x = 2 * n_h + n_l
    A = np.zeros((n_x, n_x))
    B = np.zeros((n_x, n_z))
    A[:n_h, n_h : 2 * n_h] = np.eye(n_h)
    A[n_h : 2 * n_h] = acc
    B[n_h : 2 * n_h] = acc_w
    A[2 * n_h :, n_h : 2 * n_h] = bm / b
    A[2 * n_h :, 2 * n_h :] += a_lag
    B[2 * n_h :] = a_lag @ bg / u
    # Outputs: modal coordinates, accelerations, loads.
    names = [f"q_{n}_m" for n in model.names]
    units = ["m"] * n_h
    c_rows = [np.eye(n_h, n_x)]
    d_rows = [np.zeros((n_h, n_z))]
    pilot = default_pilot_x_m(model) if pilot_x_m is None else float(pilot_x_m)
    phi, _ = model.shapes(np.array([[model.x_cg_m, 0.0], [pilot, 0.0]]))
    for j, n in enumerate(("cg_accel_g", "pilot_accel_g")):
        names.append(n)
        units.append("g")
        c_rows.append(phi[:, j][None] @ acc / G0_MPS2)
        d_rows.append(phi[:, j][None] @ acc_w / G0_MPS2)
    inertial = inertial_rows(model, table.load_names)

    def force_row(r: int, extra: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Row r of f = (1/b)(D0 a + D1 ȧ + D2 ä) + C ξ + gust, with extra d'Alembert terms on ä."""
        row_x = np.zeros(n_x)
        row_x[:n_h] = d0[r, :n_h] / b
        row_x[n_h : 2 * n_h] = d1[r, :n_h] / b
        row_x[2 * n_h :] = c_lag[r]
        ddot = d2[r, :n_h] / b + extra  # ä enters through apparent mass and d'Alembert forces
        row_x += ddot @ acc
        return row_x, (d0[r, zc] + c_lag[r] @ bg) / u + ddot @ acc_w

    for i, (n, un) in enumerate(zip(table.load_names, table.load_units, strict=True)):
        row_x, row_w = force_row(n_h + i, -inertial[i])
        names.append(n)
        units.append(un)
        c_rows.append(row_x[None])
        d_rows.append(row_w[None])
    state_names = [f"q_{n}" for n in model.names] + [f"qdot_{n}" for n in model.names] + fa.lag_state_names()
    C, D = np.vstack(c_rows), np.vstack(d_rows)
    if table.n_controls:
        from machgust.timedomain.controls import Actuators, Assembly, add_controls

        hinge = [force_row(table.hinge_rows.start + j, np.zeros(n_h)) for j in range(table.n_controls)]
        forces = tuple((names.index(n), n_h + i, -inertial[i], 1.0) for i, n in enumerate(table.load_names))
        asm = Assembly(np.arange(n_h), n_z, b, inv, phi, forces, np.array([hc for hc, _ in hinge]),
                       np.array([hd for _, hd in hinge]))
        A, B, C, D, names, units, state_names = add_controls(A, B, C, D, names, units, state_names, fa, table,
                                                             Actuators.of(controls), asm)
        n_x = A.shape[0]
    # The free airplane's plunge displacement feeds nothing back (a steady plunge carries no
    # force): it is a pure integrator, without a stationary variance. Drop it as a state and output.
    if np.all(A[:, 0] == 0.0) or np.abs(A[:, 0]).max() <= 1e-12 * np.abs(A).max():
        keep = np.arange(1, n_x)
        out = np.flatnonzero([n != f"q_{model.names[0]}_m" for n in names])
        if np.abs(C[out, 0]).max() > 1e-9 * max(np.abs(C[out]).max(), 1e-300):
            raise ModelError("state space: outputs depend on the plunge displacement; cannot drop it")
        A, B, C, D = A[np.ix_(keep, keep)], B[keep], C[np.ix_(out, keep)], D[out]
        state_names = [state_names[i] for i in keep]
        names, units = [names[i] for i in out], [units[i] for i in out]
    A = _settle_flight_path_mode(A, velocity_mps / b_ref_m)
    return StateSpaceModel(A, B, C, D, tuple(state_names), tuple(names), tuple(units),
                           fa.gust_delays_s(table, velocity_mps), float(velocity_mps), fit, table, fa,
                           tuple(c.name for c in controls))


#: Decay rate given to the neutral flight-path mode [U/b_ref].
FLIGHT_PATH_DECAY = 1e-4


def _settle_flight_path_mode(a: np.ndarray, u_over_b: float) -> np.ndarray:
    """Return A with its neutral flight-path mode given a slow decay, −FLIGHT_PATH_DECAY·U/b.

    Without gravity and speed changes, a climb at constant angle of attack (pitch and plunge
    velocity together) carries no aerodynamic force: the free airplane has an exact zero
    eigenvalue there, which the rational fit leaves near 0 (Roger within ~1e-4 U/b, minimum-state
    up to ~1.5e-3 U/b, either sign). A stationary record needs it strictly stable. The change is a
    rank-one update along the mode (A + δ v wᵀ with its right and left eigenvectors), which leaves
    every other mode as it was; settling it over 10⁴ b/U changes no load or acceleration (a faster
    decay would: it acts on the rigid-body states as a force the aerodynamics do not carry).
    """
    lam, v = np.linalg.eig(a)
    # Nothing else of the free airplane is this slow: the slowest aerodynamic lag is ~U/b and the
    # short period oscillates.
    tiny = 5e-3 * u_over_b
    rate = FLIGHT_PATH_DECAY * u_over_b
    real = np.flatnonzero((np.abs(lam) < tiny) & (np.abs(lam.imag) < 1e-12 * u_over_b))
    if real.size == 0:
        return a
    idx = real[np.argsort(np.abs(lam[real]))[:1]]
    w = np.linalg.inv(v)
    out = a.copy()
    for i in idx:
        out += np.real(np.outer(v[:, i], w[i]) * (-rate - lam[i]))
    return out


def _fit_rows(qn, k, zone_cols, method, n_lags, b_ref_m, velocity_mps, *, proper: bool = True):
    """Return (fit, AeroStateSpace) of the rows ``qn`` (A1 = A2 = 0 on the zone columns; with
    ``proper`` (Roger) the zone columns also fall off beyond the table, Q(p → ∞) = 0, and the lags
    stay apart, :data:`LAG_OPTIONS`)."""
    weights = rfa.Weights(per_element=rfa.relative_element_weights(qn))
    if method == "roger":
        fit = rfa.fit_roger(qn, k, n_lags=n_lags, optimize_lags=True, weights=weights,
                            options=LAG_OPTIONS if proper else rfa.FitOptions(),
                            no_a2=zone_cols, no_a1=zone_cols, proper=zone_cols if proper else None)
        return fit, rfa_time.roger_state_space(fit, b_ref_m, velocity_mps)
    if method == "roger-minimax":
        rowwise = rfa.fit_roger_minimax(qn, k, n_lags=n_lags, no_a2=zone_cols, no_a1=zone_cols)
        parts = [(np.array([i]), rfa_time.roger_state_space(f, b_ref_m, velocity_mps))
                 for i, f in enumerate(rowwise.fits)]
        return rowwise, _stack_rows(parts, qn.shape[1], qn.shape[2])
    if method == "minimum-state":
        ms = rfa.fit_minimum_state(qn, k, n_lags, optimize_lags=True, weights=weights,
                                   no_a2=zone_cols, no_a1=zone_cols)
        return ms, rfa_time.minimum_state_state_space(ms, b_ref_m, velocity_mps)
    raise InputError(f"--method: {method!r} is not one of 'roger', 'roger-minimax', 'minimum-state'")


def _stack_rows(parts, n_rows: int, n_cols: int) -> rfa_time.AeroStateSpace:
    """Return one AeroStateSpace from fits of disjoint row groups (block-diagonal lag states)."""
    n_x = sum(p.a_lag.shape[0] for _, p in parts)
    a = np.zeros((n_x, n_x))
    b = np.zeros((n_x, n_cols))
    c = np.zeros((n_rows, n_x))
    d0, d1, d2 = (np.zeros((n_rows, n_cols)) for _ in range(3))
    i = 0
    for rows, p in parts:
        j = i + p.a_lag.shape[0]
        a[i:j, i:j], b[i:j] = p.a_lag, p.b_lag
        c[rows, i:j] = p.c_lag
        d0[rows], d1[rows], d2[rows] = p.d0, p.d1, p.d2
        i = j
    return rfa_time.AeroStateSpace(a, b, c, d0, d1, d2)


def discretize(ss: StateSpaceModel, dt_s: float, *, other_inputs: tuple[tuple[str, str], ...] = ()) -> DiscreteModel:
    """Return the zero-order-hold discrete model at step ``dt_s``, the zone delays applied exactly.

    The gust samples w[n] are held over each step; zone z sees that held signal delayed by its
    τ_z = (m + f)·dt (modified z-transform): over [t_n, t_n+1) it reads w[n − m − 1] for the first
    f·dt and w[n − m] for the rest, so x[n+1] = Φ x[n] + e^{A(1−f)dt}Γ(f dt) B_z w[n−m−1] +
    Γ((1−f)dt) B_z w[n−m] with Γ(h) = ∫₀ʰ e^{Aσ}dσ. The discrete model therefore has two inputs per
    zone with a fractional delay (whole-sample delays m and m + 1, one input when f = 0); the
    feed-through reads the zone's gust at t_n, interpolated linearly between the two. Nothing is
    rounded to whole samples. ``other_inputs`` names the (name, unit) of inputs after the zones (the
    co-simulation block's), held without delay; by default those of ``ss`` (its control commands).
    """
    other_inputs = other_inputs or ss.extra_inputs
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise InputError(f"--dt-s: {dt_s} must be a positive step [s]")
    # ZOH discretisation is exact for any dt; what dt must resolve is the oscillatory modes (an
    # input sampled at dt carries nothing above the Nyquist frequency π/dt): at least 4 samples a
    # period of the fastest lightly damped pole (damping ratio under 0.6). Real (lag) poles, and the gust tap
    # line's Butterworth low-pass (ζ = 0.707), may be faster than 1/dt.
    p = ss.poles()
    osc = p[-p.real < 0.6 * np.abs(p)]
    w_max = float(np.abs(osc).max()) if osc.size else 0.0
    if w_max * dt_s > math.pi / 2:
        raise ModelError(f"--dt-s: {dt_s:g} s is too coarse for the model's fastest oscillatory pole "
                         f"({w_max / (2 * math.pi):.3g} Hz); use dt ≤ {math.pi / (2 * w_max):.3g} s")
    n_x, n_u = ss.b.shape
    n_z = ss.zone_delays_s.size
    delay = ss.zone_delays_s / dt_s
    whole = np.floor(delay + 1e-9)
    frac = np.where(delay - whole > 1e-9, delay - whole, 0.0)
    phi = _zoh(ss.a, np.zeros((n_x, 0)), 1.0, dt_s)[0]
    taps_b, taps_d, taps_m = [], [], []
    for z in range(n_z):
        bz, dz, f = ss.b[:, z : z + 1], ss.d[:, z], float(frac[z])
        if f == 0.0:
            taps_b.append(_zoh(ss.a, bz, 1.0, dt_s)[1][:, 0])
            taps_d.append(dz)
            taps_m.append(whole[z])
            continue
        phi_late, late = _zoh(ss.a, bz, 1.0 - f, dt_s)
        early = _zoh(ss.a, bz, f, dt_s)[1]
        taps_b += [late[:, 0], phi_late @ early[:, 0]]
        taps_d += [(1.0 - f) * dz, f * dz]
        taps_m += [whole[z], whole[z] + 1.0]
    other_b = _zoh(ss.a, ss.b[:, n_z:], 1.0, dt_s)[1] if n_u > n_z else np.zeros((n_x, 0))
    return DiscreteModel(
        dt_s=float(dt_s), a=phi, b=np.hstack([np.array(taps_b).reshape(-1, n_x).T, other_b]),
        c=ss.c.copy(), d=np.hstack([np.array(taps_d).reshape(-1, ss.d.shape[0]).T, ss.d[:, n_z:]]),
        zone_delay_samples=np.array(taps_m, float),
        input_names=("w_gust_mps", *(n for n, _ in other_inputs)), input_units=("m/s", *(u for _, u in other_inputs)),
        output_names=ss.output_names, output_units=ss.output_units, state_names=ss.state_names,
    )


def _zoh(a: np.ndarray, b: np.ndarray, fraction: float, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Return (e^{A h}, Γ(h) B) for h = fraction·dt, Γ(h) = ∫₀ʰ e^{Aσ}dσ (one exponential of the
    augmented matrix [[A, B], [0, 0]]·h)."""
    n_x, n_u = b.shape
    aug = np.zeros((n_x + n_u, n_x + n_u))
    h = fraction * dt_s
    aug[:n_x, :n_x] = a * h
    aug[:n_x, n_x:] = b * h
    e = expm(aug)
    return e[:n_x, :n_x].copy(), e[:n_x, n_x:].copy()


COSIM_INPUTS = ("theta_rad", "hdot_mps", "q_radps", "hddot_mps2", "qdot_radps2")
COSIM_UNITS = ("rad", "m/s", "rad/s", "m/s2", "rad/s2")


def assemble_cosim(model, table: AeroTable, fa: FittedAero, *, b_ref_m: float, velocity_mps: float,
                   pilot_x_m: float | None = None, controls: Sequence = ()) -> StateSpaceModel:
    """Return the co-simulation block: rigid plunge and pitch are INPUTS (from the flight-dynamics
    model), the flexible modes and the lag states are states.

    Inputs: the zone gusts (as in the free model), then pitch attitude θ, plunge rate ḣ (up), pitch
    rate q and the accelerations ḧ and q̇ (perturbations from trim): the rigid modal coordinates are
    a_plunge = h (its displacement carries no force) and a_pitch = b·θ. Outputs: ``lift_N`` and
    ``pitch_moment_Nm`` (nose-up, about the c.g.) — the whole unsteady aerodynamic force on the rigid
    modes, rigid, elastic and gust parts — then the flexible modal coordinates, the accelerations and
    the loads, as in :func:`assemble_free`.

    With ``controls`` (the table's :class:`~machgust.scenario.controls.ControlSurface` entries), as in
    :func:`assemble_free`: each actuator's [δ, δ̇] after the lag states, the commands
    ``delta_<name>_cmd_rad`` as inputs after the rigid motion, and the control outputs (deflection, rate,
    hinge moment); the deflection's lift and moment are in ``lift_N`` and ``pitch_moment_Nm``. Without
    them the control columns are left out (δ = 0).
    """
    n_h, n_z = table.n_modes, fa.n_gust(table)
    if n_h < 2 or model.names[:2] != ("plunge", "pitch"):
        raise InputError("cosim block: the modal model must start with rigid plunge and pitch")
    d0, d1, d2, c_lag, a_lag, b_lag = fa.d0, fa.d1, fa.d2, fa.c_lag, fa.a_lag, fa.b_lag
    b, u = b_ref_m, velocity_mps
    r, f = slice(0, 2), slice(2, n_h)
    n_f = n_h - 2
    zc = slice(n_h, n_h + n_z)  # control columns, if any, stay at δ = 0 in this block
    bm, bg = b_lag[:, :n_h], b_lag[:, zc]
    n_l = a_lag.shape[0]
    # Rigid modal coordinates from the inputs v = [θ, ḣ, q, ḧ, q̇]: a_r = P v, ȧ_r = Pd v, ä_r = Pdd v.
    P, Pd, Pdd = (np.zeros((2, 5)) for _ in range(3))
    P[1, 0] = b
    Pd[0, 1], Pd[1, 2] = 1.0, b
    Pdd[0, 3], Pdd[1, 4] = 1.0, b
    gm = model.gen_mass[f]
    m_eff = np.diag(gm) - d2[f, f] / b
    k_a = -np.diag(gm * model.omega_rad_s[f] ** 2) + d0[f, f] / b
    c_a = -np.diag(model.damping_g[f] * model.omega_rad_s[f] * gm) + d1[f, f] / b
    g_w = (d0[f, zc] + c_lag[f] @ bg) / u
    g_v = (d0[f, r] @ P + d1[f, r] @ Pd + d2[f, r] @ Pdd) / b
    inv = np.linalg.inv(m_eff)
    n_x = 2 * n_f + n_l
    acc = inv @ np.hstack([k_a, c_a, c_lag[f]])  # ä_f per state
    acc_u = inv @ np.hstack([g_w, g_v])  # ä_f per input [zones, v]
    n_in = n_z + 5
    A = np.zeros((n_x, n_x))
    B = np.zeros((n_x, n_in))
    A[:n_f, n_f : 2 * n_f] = np.eye(n_f)
    A[n_f : 2 * n_f] = acc
    B[n_f : 2 * n_f] = acc_u
    A[2 * n_f :, n_f : 2 * n_f] = bm[:, f] / b
    A[2 * n_f :, 2 * n_f :] += a_lag
    B[2 * n_f :, :n_z] = a_lag @ bg / u
    B[2 * n_f :, n_z:] = bm[:, r] @ Pd / b

    def force_rows(rows, extra_ddot):
        """Rows of f = (1/b)(D0 a + D1 ȧ + D2 ä) + C ξ + gust, with extra d'Alembert terms on ä."""
        ddot_f = d2[rows, f] / b + extra_ddot[:, f]
        ddot_r = d2[rows, r] / b + extra_ddot[:, r]
        cx = np.zeros((len(rows), n_x))
        cx[:, :n_f] = d0[rows, f] / b
        cx[:, n_f : 2 * n_f] = d1[rows, f] / b
        cx[:, 2 * n_f :] = c_lag[rows]
        cx += ddot_f @ acc
        du = np.zeros((len(rows), n_in))
        du[:, :n_z] = (d0[rows, zc] + c_lag[rows] @ bg) / u
        du[:, n_z:] = (d0[rows, r] @ P + d1[rows, r] @ Pd) / b + ddot_r @ Pdd
        du += ddot_f @ acc_u
        return cx, du

    names, units, C, D = [], [], [], []
    cx, du = force_rows(np.arange(2), np.zeros((2, n_h)))
    scale = np.array([[1.0], [b]])  # f_pitch = M/b
    names += ["lift_N", "pitch_moment_Nm"]
    units += ["N", "N*m"]
    C.append(cx * scale)
    D.append(du * scale)
    for j, n in enumerate(model.names[2:]):
        row = np.zeros((1, n_x))
        row[0, j] = 1.0
        names.append(f"q_{n}_m")
        units.append("m")
        C.append(row)
        D.append(np.zeros((1, n_in)))
    pilot = default_pilot_x_m(model) if pilot_x_m is None else float(pilot_x_m)
    phi, _ = model.shapes(np.array([[model.x_cg_m, 0.0], [pilot, 0.0]]))
    for j, n in enumerate(("cg_accel_g", "pilot_accel_g")):
        names.append(n)
        units.append("g")
        C.append(phi[f, j][None] @ acc / G0_MPS2)
        D.append((phi[f, j][None] @ acc_u + np.r_[np.zeros(n_z), phi[r, j] @ Pdd][None]) / G0_MPS2)
    if table.load_names:
        inertial = inertial_rows(model, table.load_names)
        cx, du = force_rows(np.arange(n_h, n_h + len(table.load_names)), -inertial)
        names += list(table.load_names)
        units += list(table.load_units)
        C.append(cx)
        D.append(du)
    state_names = ([f"q_{n}" for n in model.names[2:]] + [f"qdot_{n}" for n in model.names[2:]]
                   + fa.lag_state_names())
    c_out, d_out = np.vstack(C), np.vstack(D)
    if controls and table.n_controls:
        from machgust.timedomain.controls import Actuators, Assembly, add_controls

        n_c = table.n_controls
        hc, hd = force_rows(np.arange(table.hinge_rows.start, table.hinge_rows.stop), np.zeros((n_c, n_h)))
        forces = [(0, 0, np.zeros(n_f), 1.0), (1, 1, np.zeros(n_f), b)]
        if table.load_names:
            forces += [(names.index(n), n_h + i, -inertial[i, f], 1.0) for i, n in enumerate(table.load_names)]
        asm = Assembly(np.arange(2, n_h), n_in, b, inv, phi[f], tuple(forces), hc, hd)
        A, B, c_out, d_out, names, units, state_names = add_controls(A, B, c_out, d_out, names, units, state_names,
                                                                     fa, table, Actuators.of(controls), asm)
    elif controls:
        raise InputError("cosim block: controls given but the GAF table has no control columns")
    return StateSpaceModel(A, B, c_out, d_out, tuple(state_names), tuple(names), tuple(units),
                           fa.gust_delays_s(table, velocity_mps), float(velocity_mps), fa.fit, table, fa)
