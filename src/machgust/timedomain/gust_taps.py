"""The gust columns of the time model as a tap line through a low-pass.

A rational fit of the gust columns in the Laplace variable extrapolates beyond the GAF table, and the
tail-root loads' fits grow there (their gust transfer is dominated by the penetration delays, which a
few lags cannot follow). Here the gust part of every aerodynamic row r (generalized forces, loads, hinge
moments), per unit gust at x = 0, is instead

    f_r(t) = LPF[ Σ_k h_rk w(t − k Δ) ],   LPF(s) = ω_c² / (s² + √2 ω_c s + ω_c²),

taps on the gust with pure delays k Δ — exactly what the time model's gust zones already are, so the
discretisation (fractional delays), the steppers and the FMU take them unchanged — and two states per
row. The rational fit then keeps only the motion and control columns.

The taps are the least-squares fit, with the low-pass divided out, of the table's gust transfer
T_r(ω) = Σ_z Q_rz(k)/U e^{−iωτ_z}: over the band (the zone columns interpolated by cubic splines in ω,
the zone delays applied exactly), continued over [1, :data:`TRANSITION`]·ω_top by the last table value
with the zone delays and a cosine taper to zero, and held at zero from there to the tap line's Nyquist
frequency π/Δ with weight :data:`STOP_WEIGHT`. Beyond the table the model's gust forces therefore fall
off, as the seed paper notes they physically do once the gust wavelength is shorter than the chord.

Every row's gust part is on the tap line (not only the loads'): the d'Alembert load rows subtract the
inertia of the modes' response, and the two cancel beyond the band only if both see the same gust
transfer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from machgust.aero.table import AeroTable

#: Low-pass corner over the table's top frequency.
CORNER = 1.5
#: Taps per period of the table's top frequency (Δ = 1/(TAPS_PER_PERIOD · f_top)).
TAPS_PER_PERIOD = 6.0
#: The kernel's length beyond the last zone delay, in units of b_ref/U.
KERNEL_CHORDS = 16.0
#: End of the taper beyond the table, over its top frequency.
TRANSITION = 1.6
#: Weight of the stop band (zero target from the taper's end to π/Δ) in the least squares.
STOP_WEIGHT = 0.01
#: Weight of the taper (the continuation beyond the table) in the least squares.
TAPER_WEIGHT = 0.003


@dataclass(frozen=True)
class TapLine:
    """The gust part of every aerodynamic row: ``h`` (n_rows, n_taps) per m/s of gust at the tap
    delays ``delays_s`` (n_taps,), through the second-order low-pass at ``corner_rad_s``.
    ``errors`` (n_rows,): max over the table of |fit − T_r| / max |T_r|."""

    delays_s: np.ndarray
    h: np.ndarray
    corner_rad_s: float
    errors: np.ndarray

    @property
    def n_taps(self) -> int:
        return int(self.delays_s.size)

    def lowpass(self, omega: np.ndarray) -> np.ndarray:
        s = 1j * np.asarray(omega, float) / self.corner_rad_s
        return 1.0 / (s * s + math.sqrt(2.0) * s + 1.0)

    def transfer(self, omega: np.ndarray) -> np.ndarray:
        """Return the rows' gust transfer per m/s at x = 0, complex (n_ω, n_rows), delays included."""
        omega = np.asarray(omega, float)
        return (np.exp(-1j * omega[:, None] * self.delays_s[None, :]) @ self.h.T) * self.lowpass(omega)[:, None]

    def lag_form(self, velocity_mps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return (a_lag, b_lag, c_lag, d0) of the low-pass states in the fitted aerodynamics' rate-free
        form (columns: the taps per unit w/U): ξ' = A ξ + A B w/U, f = C ξ + (D0 + C B) w/U, with
        A B/U = [0; ω_c² h] and D0 + C B = 0 (no feed-through). States: [x_r, ẋ_r] per row, in units of
        the row's Σ_k |h_rk| (per m/s of gust), so that they are of order one like the lag states of the
        rational fit (states in force units would make the stationary covariance span 10¹³)."""
        n_r, n_t = self.h.shape
        wc = self.corner_rad_s
        a = np.zeros((2 * n_r, 2 * n_r))
        b = np.zeros((2 * n_r, n_t))
        c = np.zeros((n_r, 2 * n_r))
        for r in range(n_r):
            i = 2 * r
            scale = float(np.abs(self.h[r]).sum()) or 1.0
            a[i, i + 1], a[i + 1, i], a[i + 1, i + 1] = 1.0, -wc * wc, -math.sqrt(2.0) * wc
            b[i] = -velocity_mps * self.h[r] / scale  # A⁻¹ [0; ω_c² h] U, per unit of the state
            c[r, i] = scale
        return a, b, c, -(c @ b)


def table_gust_transfer(table: AeroTable, omega: np.ndarray, velocity_mps: float, b_ref_m: float) -> np.ndarray:
    """Return every row's gust transfer per m/s at x = 0 from the table, complex (n_ω, n_rows): the zone
    columns interpolated by cubic splines in ω (at the table's own k, the table itself), zone delays
    applied exactly."""
    om_tab = table.k * velocity_mps / b_ref_m
    q = table.q[:, :, table.zone_columns] / velocity_mps
    tau = table.zones.delays_s(velocity_mps)
    omega = np.asarray(omega, float)
    qi = CubicSpline(om_tab, q, axis=0)(omega)
    return np.einsum("krz,kz->kr", qi, np.exp(-1j * omega[:, None] * tau[None, :]))


def fit_tap_line(table: AeroTable, *, b_ref_m: float, velocity_mps: float) -> TapLine:
    """Return the tap line of every row of ``table`` (the module docstring)."""
    u, b = velocity_mps, b_ref_m
    om_tab = table.k * u / b
    w_top = float(om_tab[-1])
    tau_z = table.zones.delays_s(u)
    wc = CORNER * w_top
    dlt = 2.0 * math.pi / (TAPS_PER_PERIOD * w_top)
    n_taps = int(math.ceil((float(tau_z.max()) + KERNEL_CHORDS * b / u) / dlt)) + 1
    taus = np.arange(n_taps) * dlt
    line = TapLine(taus, np.zeros((table.q.shape[1], n_taps)), wc, np.zeros(table.q.shape[1]))
    om_in = np.linspace(float(om_tab[0]), w_top, 4 * om_tab.size)
    t_in = table_gust_transfer(table, om_in, u, b)
    om_out = np.linspace(1.001 * w_top, math.pi / dlt, 300)
    x = (om_out - w_top) / ((TRANSITION - 1.0) * w_top)
    taper = np.where(x < 1.0, 0.5 * (1.0 + np.cos(np.pi * np.clip(x, 0.0, 1.0))), 0.0)
    q_top = table.q[-1, :, table.zone_columns] / u  # (n_rows, n_z)
    cont = (np.exp(-1j * om_out[:, None] * tau_z[None, :]) @ q_top.T) * taper[:, None]
    e_in = np.exp(-1j * om_in[:, None] * taus[None, :]) * line.lowpass(om_in)[:, None]
    e_out = np.exp(-1j * om_out[:, None] * taus[None, :]) * line.lowpass(om_out)[:, None]
    w_out = np.where(x < 1.0, TAPER_WEIGHT, STOP_WEIGHT)[:, None]
    lhs = np.vstack([e_in, w_out * e_out])
    rhs = np.vstack([t_in, w_out * cont])
    h = np.linalg.lstsq(np.vstack([lhs.real, lhs.imag]), np.vstack([rhs.real, rhs.imag]), rcond=None)[0].T
    line = TapLine(taus, h, wc, np.zeros(h.shape[0]))
    exact = table_gust_transfer(table, om_tab, u, b)
    scale = np.abs(exact).max(axis=0)
    err = np.abs(line.transfer(om_tab) - exact).max(axis=0) / np.where(scale > 0, scale, 1.0)
    return TapLine(taus, h, wc, err)
