"""Time-domain gust response: the discrete aeroelastic block driven by filtered von Kármán (or
Dryden) turbulence, started from its stationary covariance, with the rms check against the PSD.

Stationary start: the turbulence filter (x_f), the gust delay line (w[n−1] … w[n−H]) and the
aeroelastic state (x_a) form one linear system driven by white noise; its stationary covariance P
(discrete Lyapunov) is sampled with the run's Generator, so records need no transient discarded.
The same P gives each output's exact stationary variance for this filter and dt (``rms_psd``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_lyapunov

from machgust.errors import InputError
from machgust.gust.turbulence import DiscreteFilter
from machgust.timedomain.discrete import DiscreteModel, simulate_lti
from machgust.timedomain.gust_batch import simulate_gust_record


@dataclass(frozen=True)
class JointSystem:
    """The filter + delay line + aeroelastic block as one system z[n+1] = Φ z + Γ e, y = G z."""

    phi: np.ndarray
    gamma: np.ndarray
    g: np.ndarray
    n_f: int
    n_h: int
    covariance: np.ndarray


def joint_system(model: DiscreteModel, filt: DiscreteFilter) -> JointSystem:
    """Return the joint system and its stationary covariance (see the module docstring)."""
    n_f, n_h, n_a = filt.a_d.shape[0], model.history, model.n_states
    c_f = np.asarray(filt.c, float).reshape(1, n_f)
    d = np.floor(model.zone_delay_samples).astype(int)
    fr = model.zone_delay_samples - d
    # w[n − j] for j = 0 … H as a row over z = [x_f, w[n−1] … w[n−H], x_a].
    n = n_f + n_h + n_a

    def w_lag(j: int) -> np.ndarray:
        row = np.zeros(n)
        if j == 0:
            row[:n_f] = c_f[0]
        else:
            row[n_f + j - 1] = 1.0
        return row

    zones = np.array([(1 - f) * w_lag(di) + f * w_lag(di + 1) for di, f in zip(d, fr, strict=True)])
    phi = np.zeros((n, n))
    phi[:n_f, :n_f] = filt.a_d
    phi[n_f, :] = w_lag(0)
    for j in range(1, n_h):
        phi[n_f + j, n_f + j - 1] = 1.0
    phi[n_f + n_h :, n_f + n_h :] = model.a
    n_t = model.n_zones  # the zone taps; other inputs (commands) are held at 0
    phi[n_f + n_h :] += model.b[:, :n_t] @ zones
    gamma = np.zeros((n, filt.l_d.shape[1]))
    gamma[:n_f] = filt.l_d
    g = np.zeros((model.c.shape[0], n))
    g[:, n_f + n_h :] = model.c
    g += model.d[:, :n_t] @ zones
    p = solve_discrete_lyapunov(phi, gamma @ gamma.T)
    p = 0.5 * (p + p.T)
    # States the noise cannot reach (a control's actuator without a law in the loop) have no variance;
    # the solver leaves rounding there (~1e-20), which would start them off zero.
    reach = np.any(gamma != 0, axis=1)
    while True:
        grown = reach | np.any(phi[:, reach] != 0, axis=1)
        if np.array_equal(grown, reach):
            break
        reach = grown
    if not reach.all():
        p[~reach] = 0.0
        p[:, ~reach] = 0.0
    return JointSystem(phi, gamma, g, n_f, n_h, p)


def sample_state(js: JointSystem, rng: np.random.Generator) -> np.ndarray:
    """Return one draw of the joint state from its stationary covariance.

    The covariance is factored in correlation form, D⁻¹PD⁻¹ with D its standard deviations: the states'
    scales span many decades (gust samples, modal coordinates, force-sized lag states), and clipping the
    rounding-level negative eigenvalues of P itself would put errors of the largest variance's size on
    the smallest ones (measured: 200× a load's stationary variance at the start of a closed-loop record)."""
    std = np.sqrt(np.clip(np.diag(js.covariance), 0.0, None))
    unit = np.where(std > 0, std, 1.0)
    vals, vecs = np.linalg.eigh(js.covariance / np.outer(unit, unit))
    vals = np.clip(vals, 0.0, None)
    return std * (vecs @ (np.sqrt(vals) * rng.standard_normal(vals.size)))


@dataclass(frozen=True)
class Record:
    """One simulated record: t (n,) [s], w (n,) the gust at x = 0 [m/s], y (n, n_y) outputs."""

    t: np.ndarray
    w: np.ndarray
    y: np.ndarray


def simulate_turbulence(model: DiscreteModel, filt: DiscreteFilter, js: JointSystem, n_samples: int,
                        rng: np.random.Generator) -> Record:
    """Return a stationary turbulence record of ``n_samples`` steps (one seeded Generator)."""
    if n_samples < 2:
        raise InputError(f"--duration-s: gives {n_samples} samples; at least 2 are needed")
    z0 = sample_state(js, rng)
    e = rng.standard_normal((n_samples, js.gamma.shape[1]))
    n_f, n_h = js.n_f, js.n_h
    c_f = np.asarray(filt.c, float).reshape(1, n_f)
    w, _ = simulate_lti(filt.a_d, filt.l_d, c_f, np.zeros((1, e.shape[1])), e, z0[:n_f])
    w = w[:, 0]
    history = z0[n_f : n_f + n_h][::-1]  # oldest first
    y, _ = simulate_gust_record(model, w, z0[n_f + n_h :], history)
    return Record(np.arange(n_samples) * model.dt_s, w, y)


def stationary_rms(js: JointSystem) -> np.ndarray:
    """Return each output's exact stationary rms for this filter and dt, (n_y,)."""
    return np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", js.g, js.covariance, js.g), 0.0))


def statistical_bandwidth_hz(js: JointSystem, dt_s: float) -> np.ndarray:
    """Return B_e = (∫G df)²/∫G² df [Hz] of each output's one-sided spectrum G (to Nyquist), exactly.

    By Parseval, ∫₀^{f_N} G² df = 2 dt Σ_m R[m]² over the output's autocovariance R[m] = g Φ^|m| P gᵀ,
    and Σ_{m≥0} R[m]² = g X gᵀ with X = Φ X Φᵀ + v vᵀ, v = P gᵀ (a Stein equation per output). One
    bilinear transform and one real Schur form of Φ serve every output; each then takes one triangular
    Sylvester solve. No frequency grid, so a lightly damped peak (a closed loop's, say) is never missed
    — a grid coarser than the peak's width overstates B_e and understates the rms interval.
    """
    from scipy.linalg import lu_factor, lu_solve, schur
    from scipy.linalg.lapack import dtrsyl

    phi = js.phi
    n = phi.shape[0]
    eye = np.eye(n)
    lu = lu_factor(phi + eye)
    # X − Φ X Φᵀ = W  ⇔  M X + X Mᵀ = −2 (Φ + I)⁻¹ W (Φ + I)⁻ᵀ,  M = (Φ + I)⁻¹ (Φ − I)
    t, u = schur(lu_solve(lu, phi - eye), output="real")
    out = np.zeros(js.g.shape[0])
    for i, g in enumerate(js.g):
        v = js.covariance @ g
        r0 = float(g @ v)
        if r0 <= 0.0:
            continue  # an output the noise does not reach: no bandwidth (rms_interval gives [0, 0])
        s = u.T @ lu_solve(lu, v)
        y, scale, info = dtrsyl(t, t, -2.0 * np.outer(s, s), trana="N", tranb="T", isgn=1)
        if info < 0:
            raise RuntimeError(f"statistical bandwidth: LAPACK dtrsyl argument {-info} is invalid")
        gu = u.T @ g
        sum_sq = float(gu @ (y / scale) @ gu)  # Σ_{m≥0} R[m]²
        out[i] = r0 * r0 / (2.0 * dt_s * max(2.0 * sum_sq - r0 * r0, 1e-300))
    return out


def rms_interval(rms_pred: np.ndarray, bandwidth_hz: np.ndarray, duration_s: float,
                 z: float = 1.959963984540054) -> tuple[np.ndarray, np.ndarray]:
    """Return the 95 % interval of a record's rms: rms·(1 ± z ε), ε = 1/(2√(B_e T)) (NOTES)."""
    be = np.asarray(bandwidth_hz, float) * duration_s
    # an output the input does not reach (rms 0, no bandwidth: a control's δ without a law) has [0, 0]
    eps = 1.0 / (2.0 * np.sqrt(np.where(be > 0, be, 1.0)))
    return rms_pred * (1.0 - z * eps), rms_pred * (1.0 + z * eps)


def check_dt(model_poles_rad_s: float, dt_s: float) -> None:
    if model_poles_rad_s * dt_s > math.pi / 2:
        raise InputError(f"--dt-s: {dt_s:g} s is too coarse; use ≤ {math.pi / 2 / model_poles_rad_s:.3g} s")


def turbulence_start(js: JointSystem, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Return (x0, w_history) that :func:`simulate_turbulence` starts from when given
    ``np.random.default_rng(seed)`` fresh (its first draw is the stationary joint state)."""
    z0 = sample_state(js, np.random.default_rng(seed))
    return z0[js.n_f + js.n_h :].copy(), z0[js.n_f : js.n_f + js.n_h][::-1].copy()
