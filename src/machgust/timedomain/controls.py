"""Control surfaces in the time model: the control columns and hinge rows of the rational fit, and the
actuators that turn a command δ_cmd into the deflection δ.

Fit. The control columns (per rad of δ) are fitted with all three polynomial terms A0, A1, A2 — δ̇ and
δ̈ are states of the actuator, unlike the gust zones' rates — and with the lag roots and output
matrix of the fit of the modes and zones, held fixed (the modes and zones are fitted first, exactly as
without controls): for fixed lags the least squares is linear in the control columns' A1, A2 and lag
input coefficients E, Q_c(p) ≈ A0 + A1 p + A2 p² + C_lag diag(p/(p + γ)) E_c, with A0 = Re Q_c(k[0]).
The hinge-moment rows (outputs only, they feed no dynamics) are one more row group with lags of its own.

Actuators (:mod:`machgust.scenario.controls`): δ̈ = ω_a²(δ_cmd − δ) − 2ζ_aω_a δ̇, ω_a = 2π·actuator_hz,
states [δ, δ̇] per control after the lag states; the command enters the aerodynamic forces through
D2·δ̈ (a feed-through of δ_cmd into accelerations and loads). The extra inputs are ``delta_<name>_cmd_rad``,
the extra outputs per control ``delta_<name>_rad``, ``delta_rate_<name>_rad_s`` and
``hinge_moment_<name>_Nm`` (the aerodynamic hinge moment, positive trailing edge down: the flap's own
inertia is not modelled).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from machgust.errors import InputError, ModelError
from machgust.response.frequency import G0_MPS2
from machgust.response.plant import Actuators
from machgust.timedomain import rfa
from machgust.timedomain import rfa_statespace as rfa_time


def fit_control_columns(part: rfa_time.AeroStateSpace, qn: np.ndarray, k: np.ndarray, b_ref_m: float,
                        velocity_mps: float) -> rfa_time.AeroStateSpace:
    """Return ``part`` (the realisation of some rows' modes and zones) with the control columns ``qn``
    (complex (n_k, n_rows, n_c), the rows scaled as fitted) added at its lags (the module docstring).

    Each column's least squares weights every element by 1/max_k |Q| (:func:`rfa.relative_element_weights`).
    """
    tau = b_ref_m / velocity_mps
    a = part.a_lag
    if np.any(a - np.diag(np.diag(a))):
        raise ModelError("control columns: the lag matrix of the fit is not diagonal")
    lags = -np.diag(a) * tau
    c = part.c_lag
    n_k, n_rows, n_c = qn.shape
    n_x = lags.size
    p = 1j * np.asarray(k, float)
    a0 = qn[0].real
    y = qn - a0[None]
    basis = p[:, None] / (p[:, None] + lags[None, :])  # (n_k, n_x)
    # unknowns per column: A1 (n_rows), A2 (n_rows), E (n_x); equations: every (k, row)
    m = np.zeros((n_k, n_rows, 2 * n_rows + n_x), complex)
    idx = np.arange(n_rows)
    m[:, idx, idx] = p[:, None]
    m[:, idx, n_rows + idx] = (p * p)[:, None]
    m[:, :, 2 * n_rows :] = basis[:, None, :] * c[None, :, :]
    w = rfa.relative_element_weights(qn)  # (n_rows, n_c)
    d1, d2, e = np.zeros((n_rows, n_c)), np.zeros((n_rows, n_c)), np.zeros((n_x, n_c))
    for j in range(n_c):
        mj = m * w[None, :, j, None]
        lhs = np.concatenate([mj.real, mj.imag]).reshape(-1, m.shape[2])
        rhs = np.concatenate([(y[:, :, j] * w[None, :, j]).real, (y[:, :, j] * w[None, :, j]).imag]).ravel()
        norm = np.linalg.norm(lhs, axis=0)
        norm[norm == 0] = 1.0
        sol = np.linalg.lstsq(lhs / norm, rhs, rcond=None)[0] / norm
        d1[:, j], d2[:, j], e[:, j] = sol[:n_rows], sol[n_rows : 2 * n_rows], sol[2 * n_rows :]
    return rfa_time.AeroStateSpace(a, np.hstack([part.b_lag, e]), c, np.hstack([part.d0, a0]),
                                   np.hstack([part.d1, d1 * tau]), np.hstack([part.d2, d2 * tau**2]))


def realisation_errors(fa, table, b_ref_m: float, velocity_mps: float) -> np.ndarray:
    """Return max_k |fit − Q| / max_k |Q| of every element of ``table.q`` for the fitted aerodynamics
    ``fa`` (a :class:`~machgust.timedomain.statespace.FittedAero`), float (n_rows, n_cols): the
    realisation itself evaluated at the table's k (zones rate-free, as assembled)."""
    q_fit = fa.table_transfer(table, table.k, b_ref_m, velocity_mps)
    scale = np.abs(table.q).max(axis=0)
    return np.abs(q_fit - table.q).max(axis=0) / np.where(scale > 0, scale, 1.0)


@dataclass(frozen=True)
class Assembly:
    """What :func:`add_controls` needs of a model's assembly (:func:`~machgust.timedomain.statespace.assemble_free`
    or :func:`~machgust.timedomain.statespace.assemble_cosim`).

    ``modes``: the table's modes that are states, in state order (the model's states are their
    coordinates, their rates, then the lag states); ``n_in``: the inputs before the commands; ``b``:
    b_ref [m]; ``inv``: (M − D2/b)⁻¹ over those modes; ``phi``: their shapes at the c.g. and the pilot
    (n_m, 2); ``forces``: the outputs that are aerodynamic force rows, (output index, table row, extra
    ä coefficients over the state modes (the d'Alembert rows of loads, n_m), scale of the row);
    ``hinge_c``, ``hinge_d``: the hinge-moment outputs without the deflection terms (n_c, n_x), (n_c, n_in).
    """

    modes: np.ndarray
    n_in: int
    b: float
    inv: np.ndarray
    phi: np.ndarray
    forces: tuple[tuple[int, int, np.ndarray, float], ...]
    hinge_c: np.ndarray
    hinge_d: np.ndarray


def add_controls(A, B, C, D, names, units, state_names, fa, table, act: Actuators, asm: Assembly):
    """Return (A, B, C, D, names, units, state_names) of the model with the actuator states [δ, δ̇]
    (after the lag states), the command inputs (after the model's other inputs) and the control outputs
    appended (the module docstring); every other entry is left as it was."""
    if act.names != table.controls:
        raise InputError(f"controls: actuators {act.names} do not match the table's controls {table.controls}")
    m, n_in, b = asm.modes, asm.n_in, asm.b
    n_m = m.size
    n_c = len(act.names)
    cc = slice(fa.d0.shape[1] - n_c, fa.d0.shape[1])  # the realisation's control columns: its last
    d0, d1, d2 = fa.d0, fa.d1, fa.d2
    om2 = act.omega_rad_s**2
    two_zw = 2.0 * act.damping * act.omega_rad_s
    n_x0 = A.shape[0]
    n_x = n_x0 + 2 * n_c
    sd, sr = slice(n_x0, n_x0 + n_c), slice(n_x0 + n_c, n_x)

    def delta_terms(rows):
        """f per [δ, δ̇] (δ̈ eliminated through the actuator) and per δ_cmd, of the force rows ``rows``."""
        return (np.hstack([d0[rows, cc] - d2[rows, cc] * om2, d1[rows, cc] - d2[rows, cc] * two_zw]),
                d2[rows, cc] * om2)

    f_d, f_c = delta_terms(m)
    acc_d = asm.inv @ f_d  # ä per [δ, δ̇]
    acc_c = asm.inv @ f_c  # ä per δ_cmd
    A2 = np.zeros((n_x, n_x))
    B2 = np.zeros((n_x, n_in + n_c))
    A2[:n_x0, :n_x0] = A
    B2[:n_x0, :n_in] = B
    A2[n_m : 2 * n_m, n_x0:] = acc_d
    B2[n_m : 2 * n_m, n_in:] = acc_c
    A2[2 * n_m : n_x0, sr] = fa.b_lag[:, cc]  # lag states driven by δ̇ (a state)
    A2[sd, sr] = np.eye(n_c)
    A2[sr, sd] = -np.diag(om2)
    A2[sr, sr] = -np.diag(two_zw)
    B2[sr, n_in:] = np.diag(om2)
    C2 = np.zeros((C.shape[0], n_x))
    D2 = np.zeros((C.shape[0], n_in + n_c))
    C2[:, :n_x0], D2[:, :n_in] = C, D
    for i, n in enumerate(names):
        if n in ("cg_accel_g", "pilot_accel_g"):
            j = ("cg_accel_g", "pilot_accel_g").index(n)
            C2[i, n_x0:] = asm.phi[:, j] @ acc_d / G0_MPS2
            D2[i, n_in:] = asm.phi[:, j] @ acc_c / G0_MPS2
    for row, r, extra, scale in asm.forces:
        ddot = d2[r, m] / b + extra
        fd, fc = delta_terms(slice(r, r + 1))
        C2[row, n_x0:] = (fd[0] + ddot @ acc_d) * scale
        D2[row, n_in:] = (fc[0] + ddot @ acc_c) * scale
    rows_c, rows_d = [], []
    new_names, new_units = [], []
    for j, nm in enumerate(act.names):
        e_d, e_r = np.zeros(n_x), np.zeros(n_x)
        e_d[n_x0 + j], e_r[n_x0 + n_c + j] = 1.0, 1.0
        r = table.hinge_rows.start + j
        ddot = d2[r, m] / b
        fd, fc = delta_terms(slice(r, r + 1))
        hx = np.zeros(n_x)
        hx[:n_x0] = asm.hinge_c[j]
        hx[n_x0:] = fd[0] + ddot @ acc_d
        hd = np.zeros(n_in + n_c)
        hd[:n_in] = asm.hinge_d[j]
        hd[n_in:] = fc[0] + ddot @ acc_c
        rows_c += [e_d, e_r, hx]
        rows_d += [np.zeros(n_in + n_c), np.zeros(n_in + n_c), hd]
        new_names += [f"delta_{nm}_rad", f"delta_rate_{nm}_rad_s", f"hinge_moment_{nm}_Nm"]
        new_units += ["rad", "rad/s", "N*m"]
    C2 = np.vstack([C2, np.array(rows_c)])
    D2 = np.vstack([D2, np.array(rows_d)])
    states = list(state_names) + [f"delta_{n}" for n in act.names] + [f"deltadot_{n}" for n in act.names]
    return A2, B2, C2, D2, list(names) + new_names, list(units) + new_units, states
