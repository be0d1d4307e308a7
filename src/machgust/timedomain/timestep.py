"""The time step of the discrete model, chosen from the scenario's band.

The discrete model holds the gust samples over each step (zero-order hold, zone delays exact), so it
reproduces the continuous model for what the samples carry: its stationary rms under the turbulence
filter departs from the continuous model's by the part of the response near and above the Nyquist
frequency. The default step is the largest of :data:`CANDIDATES_S` at which the discrete stationary
rms (exact, discrete Lyapunov of filter + delay line + model) is within :data:`DT_RMS_TOLERANCE` of
the continuous one (frequency integral of the continuous model under the same filter, zone delays
exact) on every load and acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CANDIDATES_S = (0.005, 0.004, 0.0025, 0.002, 0.001)
"""Steps tried for the default, largest first [s] (200 Hz … 1 kHz)."""

DT_RMS_TOLERANCE = 0.01
"""The default step keeps every load's and acceleration's discrete stationary rms within 1 % of the
continuous model's."""


@dataclass(frozen=True)
class StepChoice:
    """The chosen step ``dt_s`` [s], a sentence saying why (``reason``) and the worst relative rms
    difference discrete / continuous − 1 at that step (``rms_rel_diff``, signed)."""

    dt_s: float
    reason: str
    rms_rel_diff: float


def continuous_rms(ss, filter_model, n_freq: int = 20000) -> np.ndarray:
    """Return each output's stationary rms, float (n_y,), of the continuous model ``ss`` driven by the
    continuous shaping filter ``filter_model`` (:class:`machgust.gust.turbulence.FilterModel`): the
    trapezoidal integral of |H|²·Φ on a geometric grid from 1e-4 rad/s to 1e3 × the model's fastest
    pole, beyond which nothing is left of a strictly proper model under a falling spectrum."""
    top = 1e3 * max(float(np.abs(ss.poles()).max()), 1.0)
    omega = np.geomspace(1e-4, top, n_freq)
    g = np.abs(ss.frequency_response(omega)) ** 2 * filter_model.psd(omega)[:, None]
    return np.sqrt(np.trapezoid(g, omega, axis=0))


def choose_dt(ss, filter_model, *, candidates=CANDIDATES_S, tolerance: float = DT_RMS_TOLERANCE) -> StepChoice:
    """Return the largest candidate step whose discrete model reproduces the continuous stationary rms
    of every load and acceleration within ``tolerance`` (see the module docstring); the closest
    candidate, saying so, when none does. Steps too coarse for the fastest oscillatory pole are skipped."""
    from machgust.errors import ModelError
    from machgust.gust.turbulence import discretize_filter
    from machgust.timedomain.statespace import discretize
    from machgust.timedomain.timeseries import joint_system, stationary_rms

    checked = np.array([not n.startswith(("q_", "delta_")) for n in ss.output_names])  # loads and accelerations
    ref = continuous_rms(ss, filter_model)[checked]
    best = None
    for dt in candidates:
        try:
            dm = discretize(ss, dt)
        except ModelError:
            continue
        rms = stationary_rms(joint_system(dm, discretize_filter(filter_model, dt)))[checked]
        diff = rms / ref - 1.0
        worst = float(diff[np.argmax(np.abs(diff))])
        if abs(worst) <= tolerance:
            return StepChoice(float(dt), f"the largest of {', '.join(f'{c * 1e3:g}' for c in candidates)} ms at "
                              f"which every load's and acceleration's discrete stationary rms is within "
                              f"{100 * tolerance:g} % of the continuous model's (worst {100 * worst:+.2f} %)", worst)
        if best is None or abs(worst) < abs(best[1]):
            best = (dt, worst)
    if best is None:
        raise ModelError("time step: every candidate step is too coarse for the model's fastest oscillatory pole")
    dt, worst = best
    return StepChoice(float(dt), f"no candidate step of {', '.join(f'{c * 1e3:g}' for c in candidates)} ms reaches "
                      f"{100 * tolerance:g} % of the continuous model's stationary rms on every load and "
                      f"acceleration; the closest ({100 * worst:+.2f} %)", worst)
