"""The stationary start and the rms interval of turbulence records (machgust.timedomain.timeseries)."""

import math

import numpy as np
import pytest
from scipy.linalg import solve_discrete_lyapunov

from machgust.timedomain.timeseries import JointSystem, sample_state, statistical_bandwidth_hz


def _joint(phi, gamma, g):
    p = solve_discrete_lyapunov(phi, gamma @ gamma.T)
    return JointSystem(phi, gamma, g, phi.shape[0], 0, 0.5 * (p + p.T))


@pytest.mark.parametrize("a", [0.0, 0.5, 0.99, 0.9995])
def test_statistical_bandwidth_of_a_first_order_process_is_exact(a):
    # AR(1), R[m] = R0 a^|m|: B_e = (∫G)²/∫G² = (1 − a²)/(2 dt (1 + a²)) (white noise: the Nyquist
    # frequency). Exact algebra on both sides: round-off only.
    dt = 0.01
    js = _joint(np.array([[a]]), np.array([[1.0]]), np.array([[2.0]]))
    want = (1 - a * a) / (2 * dt * (1 + a * a))
    assert statistical_bandwidth_hz(js, dt)[0] == pytest.approx(want, rel=1e-10)


def test_statistical_bandwidth_matches_its_definition_on_a_frequency_grid():
    # A random stable system: (∫G df)²/∫G² df by the trapezoid rule on 20,001 frequencies to Nyquist,
    # against the Stein-equation form. The spectrum is smooth (poles within 0.97), so the grid resolves it
    # to far better than the 1e-6 bound.
    rng = np.random.default_rng(1)
    n, dt = 40, 0.01
    a = rng.standard_normal((n, n))
    a *= 0.97 / np.abs(np.linalg.eigvals(a)).max()
    js = _joint(a, rng.standard_normal((n, 2)), rng.standard_normal((3, n)))
    f = np.linspace(0.0, 0.5 / dt, 20_001)
    spec = np.array([np.sum(np.abs(js.g @ np.linalg.solve(np.eye(n) - a * z, js.gamma * z)) ** 2, axis=1)
                     for z in np.exp(-2j * np.pi * f * dt)])
    grid = np.trapezoid(spec, f, axis=0) ** 2 / np.trapezoid(spec**2, f, axis=0)
    assert np.allclose(statistical_bandwidth_hz(js, dt), grid, rtol=1e-6, atol=0)


def test_unreached_outputs_have_no_bandwidth():
    phi = np.diag([0.5, 0.8])
    js = _joint(phi, np.array([[1.0], [0.0]]), np.array([[1.0, 0.0], [0.0, 1.0]]))
    be = statistical_bandwidth_hz(js, 0.01)
    assert be[0] > 0 and be[1] == 0.0


def test_stationary_draws_keep_every_states_variance_whatever_its_scale():
    # States whose standard deviations span 13 decades (as gust samples, modal coordinates and force-sized
    # lag states do), correlated: each state's sample variance over 4000 draws is its own variance within
    # the sampling error (4σ of a variance estimate, √(2/n)); a factorisation of the unscaled covariance
    # would bury the small states under the large ones' rounding.
    rng = np.random.default_rng(3)
    n = 12
    m = rng.standard_normal((n, n))
    corr = m @ m.T + 0.05 * np.eye(n)
    d = np.sqrt(np.diag(corr))
    corr /= np.outer(d, d)
    std = np.logspace(-6, 7, n)
    p = corr * np.outer(std, std)
    js = JointSystem(np.zeros((n, n)), np.zeros((n, 1)), np.eye(n), n, 0, p)
    draws = np.array([sample_state(js, rng) for _ in range(4000)])
    var = draws.var(axis=0)
    assert np.all(np.abs(var / np.diag(p) - 1.0) < 4 * math.sqrt(2 / 4000)), var / np.diag(p)
    # and the same seed gives the same bits
    assert np.array_equal(sample_state(js, np.random.default_rng(9)), sample_state(js, np.random.default_rng(9)))
