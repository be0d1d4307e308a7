"""Design of a gust-load-alleviation law on the time model (LQG on a balanced reduction), checked on the
frequency-domain plant of the GAFs.

Design plant: the continuous state-space model (:mod:`machgust.timedomain.statespace`) driven by the
scenario's turbulence filter (unit σ_w) through a second-order Padé approximant of each gust input's
delay (the tap line's taps; an undelayed one takes none); outputs the sensors, the objective and each
chosen control's δ and δ̇, each scaled by its open-loop rms (sensors, objective; by the frequency-domain
method) or its limit (δ, δ̇), the commands by the deflection limits.
It is reduced by balanced truncation (:mod:`machgust.gla.reduce`) to the fewest
states whose error bound is within ``plant_tolerance`` of the largest Hankel singular value and that stop
at a gap of at least 2 in them (:func:`~machgust.gla.reduce.separated_order`). On it, ``control.lqr``
weighs the scaled objective, δ, δ̇ and command alike (unit weights), and ``control.lqe`` takes
unit-intensity process noise (the filter's) and sensor noise of intensity ν² per scaled sensor; the LQG
law is reduced by balanced truncation to the lowest of ``controller_orders`` that keeps the goals. ν is
the one tuning knob: from a cautious law (large ν) to an aggressive one, every candidate is evaluated on
the closed loop (:mod:`machgust.gla.loop`) and the one with the lowest objective rms that meets every
goal is kept:

- closed loop stable (poles of the continuous state-space loop, full order);
- gain margin ≥ ``min_gain_margin_db`` and phase margin ≥ ``min_phase_margin_deg`` at each control's
  command, on the frequency-domain plant of the GAFs (its band) and on the state-space model (to 10× the
  fastest actuator frequency);
- ``limit_sigmas`` × rms of each deflection and rate at σ_w = ``sigma_w_mps`` within the control's
  limits (the larger of the two plants' rms).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from machgust.errors import InputError, ModelError
from machgust.gla.controller import Controller
from machgust.gla.loop import (
    Margin,
    close_loop,
    closed_loop_state_space,
    loop_margins,
    return_ratios,
    rms_under,
    screen_margins,
)
from machgust.gla.reduce import balanced_truncation
from machgust.response.plant import FrequencyPlant

#: Sensor-noise levels ν tried, cautious (low gain) first.
NOISE_LEVELS = (3.0, 2.0, 1.4, 1.0, 0.7, 0.5, 0.35, 0.25)


@dataclass(frozen=True)
class GlaOptions:
    """Settings of :func:`design_gla` (the module docstring).

    Attributes
    ----------
    controls : the controls the law drives (None: all of the model's).
    sensors : output names the law reads. ``objective``: the output whose rms it lowers.
    plant_tolerance : the reduced design plant's error bound relative to its largest Hankel singular value.
    controller_orders : orders tried for the law.
    noise_levels : the ν tried, cautious first.
    min_gain_margin_db, min_phase_margin_deg : the margin goals [dB], [deg].
    limit_sigmas, sigma_w_mps : deflection and rate goals: this many rms at this σ_w [m/s] within the limits.
    default_limit_rad : scale of a control without ``max_deflection`` [rad] (no deflection goal then).
    """

    controls: tuple[str, ...] | None = None
    sensors: tuple[str, ...] = ("cg_accel_g", "pilot_accel_g")
    objective: str = "pivot_bending_Nm"
    plant_tolerance: float = 0.01
    controller_orders: tuple[int, ...] = (6, 8, 10, 12)
    noise_levels: tuple[float, ...] = NOISE_LEVELS
    min_gain_margin_db: float = 6.0
    min_phase_margin_deg: float = 45.0
    limit_sigmas: float = 3.0
    sigma_w_mps: float = 1.0
    default_limit_rad: float = math.radians(10.0)


@dataclass(frozen=True)
class Candidate:
    """One evaluated law: ν, its order, the objective's closed/open rms ratio and what it failed (empty: none)."""

    noise: float
    order: int
    objective_ratio: float
    failed: tuple[str, ...]
    controller: Controller = field(repr=False)
    evaluation: dict[str, Any] = field(repr=False)


@dataclass(frozen=True)
class Plants:
    """The plant's responses the design evaluates on: the frequency-domain method from the GAF table
    (``fd``, on ``omega_fd`` [rad/s], the table's band) and the state-space model (``ss_names``, on
    ``omega_ss``, to 10× the fastest actuator), each (P_w, P_u), with the turbulence PSD per unit σ_w."""

    fd: FrequencyPlant
    omega_fd: np.ndarray
    fd_w: np.ndarray
    fd_u: np.ndarray
    phi_fd: np.ndarray
    ss_names: tuple[str, ...]
    omega_ss: np.ndarray
    ss_w: np.ndarray
    ss_u: np.ndarray
    phi_ss: np.ndarray


def _pade2(tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Return (A, B, C, D) of the second-order Padé approximant of e^{−sτ},
    (1 − sτ/2 + (sτ)²/12)/(1 + sτ/2 + (sτ)²/12)."""
    a = np.array([[0.0, 1.0], [-12.0 / tau**2, -6.0 / tau]])
    return a, np.array([[0.0], [1.0]]), np.array([[0.0, -12.0 / tau]]), 1.0


def design_plant(ss, filt, outputs: list[str], commands: list[int]):
    """Return (A, B_e, B_u, C, D_u) of the design plant (the module docstring, unscaled): white noise
    e of intensity π into ``filt`` (a :class:`~machgust.gust.turbulence.FilterModel`), the zone delays as
    Padé approximants, the model's ``outputs`` and its command columns ``commands`` (indices after the zones)."""
    n_z = ss.n_zones
    n_f = filt.a.shape[0]
    n_x = ss.a.shape[0]
    delayed = np.flatnonzero(ss.zone_delays_s > 1e-9)  # an undelayed zone (a tap at 0) takes no Padé states
    n_p = 2 * delayed.size
    n = n_f + n_p + n_x
    a = np.zeros((n, n))
    b_e = np.zeros((n, 1))
    a[:n_f, :n_f], b_e[:n_f] = filt.a, filt.b
    zone = np.zeros((n_z, n))  # each zone's gust as a row over the states
    zone[:, :n_f] = filt.c[0]
    for j, z in enumerate(delayed):
        pa, pb, pc, pd = _pade2(float(ss.zone_delays_s[z]))
        i = n_f + 2 * j
        a[i : i + 2, i : i + 2] = pa
        a[i : i + 2, :n_f] = pb @ filt.c
        zone[z, i : i + 2] = pc[0]
        zone[z, :n_f] = pd * filt.c[0]
    x = slice(n_f + n_p, n)
    a[x, x] = ss.a
    a[x] += ss.b[:, :n_z] @ zone
    b_u = np.zeros((n, len(commands)))
    b_u[x] = ss.b[:, [n_z + j for j in commands]]
    rows = [ss.output_names.index(o) for o in outputs]
    c = np.zeros((len(rows), n))
    c[:, x] = ss.c[rows]
    c += ss.d[rows][:, :n_z] @ zone
    d_u = ss.d[rows][:, [n_z + j for j in commands]]
    return a, b_e, b_u, c, d_u


def _lqg(red, n_s: int, n_c: int, noise: float):
    """Return (A_k, B_k, C_k) of the LQG law u = C_k ξ on the reduced scaled plant (rows: sensors, objective,
    δ's, δ̇'s; columns: e, commands)."""
    import control

    a, b, c, d = red.a, red.b, red.c, red.d
    g, bu = b[:, :1], b[:, 1:]
    cz, dz = c[n_s:], d[n_s:, 1:]
    q, n_cross, r = cz.T @ cz, cz.T @ dz, dz.T @ dz + np.eye(n_c)
    k, _, _ = control.lqr(a, bu, 0.5 * (q + q.T), 0.5 * (r + r.T), n_cross)
    cy, dyu = c[:n_s], d[:n_s, 1:]
    gain, _, _ = control.lqe(a, g, cy, np.eye(1), noise**2 * np.eye(n_s))
    return a - bu @ k - gain @ (cy - dyu @ k), gain, -k


def _channels(ctl: Controller, controls) -> list[int]:
    """Return the positions of ``controls``' commands among the law's."""
    return [ctl.commands.index(f"delta_{c.name}_cmd_rad") for c in controls]


def screen(ctl: Controller, plants: Plants, controls, options: GlaOptions) -> list[str]:
    """Return the margin goals a law misses by :func:`~machgust.gla.loop.screen_margins` (both plants)."""
    failed = []
    for w, pu, names in ((plants.omega_fd, plants.fd_u, plants.fd.names),
                         (plants.omega_ss, plants.ss_u, plants.ss_names)):
        ratios = return_ratios(pu, ctl.frequency_response(w), [names.index(s) for s in ctl.sensors],
                               _channels(ctl, controls))
        g, p = screen_margins(ratios)
        for c, gi, pi in zip(controls, g, p, strict=True):
            if gi < options.min_gain_margin_db or pi < options.min_phase_margin_deg:
                failed.append(f"{c.name}: margins {gi:.1f} dB, {pi:.1f}° (screen)")
    return failed


def evaluate(ctl: Controller, plants: Plants, ss, controls, options: GlaOptions) -> tuple[dict[str, Any], list[str]]:
    """Return the closed-loop figures of a law (JSON-able) and the goals it misses (the module docstring)."""
    fd = plants.fd
    s_fd = [fd.names.index(s) for s in ctl.sensors]
    s_ss = [plants.ss_names.index(s) for s in ctl.sensors]
    k_fd, k_ss = ctl.frequency_response(plants.omega_fd), ctl.frequency_response(plants.omega_ss)
    y_fd, _ = close_loop(plants.fd_w, plants.fd_u, k_fd, s_fd)
    y_ss, _ = close_loop(plants.ss_w, plants.ss_u, k_ss, s_ss)
    open_fd, closed_fd = rms_under(plants.fd_w, plants.omega_fd, plants.phi_fd), rms_under(y_fd, plants.omega_fd,
                                                                                             plants.phi_fd)
    open_ss, closed_ss = rms_under(plants.ss_w, plants.omega_ss, plants.phi_ss), rms_under(y_ss, plants.omega_ss,
                                                                                             plants.phi_ss)
    m_fd = loop_margins(plants.fd_u, k_fd, s_fd, plants.omega_fd, _channels(ctl, controls))
    m_ss = loop_margins(plants.ss_u, k_ss, s_ss, plants.omega_ss, _channels(ctl, controls))
    poles = np.linalg.eigvals(closed_loop_state_space(ss, ctl).a)
    failed: list[str] = []
    if not np.all(poles.real < 0):
        failed.append("closed loop unstable")
    names = [c.name for c in controls]
    limits = []
    for i, c in enumerate(controls):
        for m, where in ((m_fd[i], "GAF plant"), (m_ss[i], "state space")):
            if m.gain_db < options.min_gain_margin_db:
                failed.append(f"{c.name}: gain margin {m.gain_db:.1f} dB ({where})")
            if m.phase_deg < options.min_phase_margin_deg:
                failed.append(f"{c.name}: phase margin {m.phase_deg:.1f}° ({where})")
        entry: dict[str, Any] = {"name": c.name}
        for kind, limit, unit in (("deflection", c.max_deflection_rad, "rad"), ("rate", c.max_rate_rad_s, "rad/s")):
            out = f"delta_{c.name}_rad" if kind == "deflection" else f"delta_rate_{c.name}_rad_s"
            r = max(float(closed_fd[fd.names.index(out)]), float(closed_ss[plants.ss_names.index(out)]))
            entry[f"{kind}_rms_per_sigma_w"] = r
            entry[f"{kind}_unit"] = unit
            entry[f"max_{kind}"] = limit
            use = None if limit is None else options.limit_sigmas * r * options.sigma_w_mps / limit
            entry[f"{kind}_limit_use"] = use
            if use is not None and use > 1.0:
                failed.append(f"{c.name}: {options.limit_sigmas:g} × rms {kind} is {use:.2f} of its limit")
        limits.append(entry)
    osc = poles[poles.imag > 1e-9]
    evaluation = {
        "frequency_domain": {"open_rms": dict(zip(fd.names, map(float, open_fd), strict=True)),
                             "closed_rms": dict(zip(fd.names, map(float, closed_fd), strict=True))},
        "state_space": {"open_rms": dict(zip(plants.ss_names, map(float, open_ss), strict=True)),
                        "closed_rms": dict(zip(plants.ss_names, map(float, closed_ss), strict=True))},
        "margins": [{"control": n, "gaf_plant": _margin(a), "state_space": _margin(b)}
                    for n, a, b in zip(names, m_fd, m_ss, strict=True)],
        "limits": limits,
        "closed_loop_poles": {
            "max_real_1_per_s": float(poles.real.max()), "stable": bool(np.all(poles.real < 0)),
            "oscillatory": [{"freq_hz": float(abs(p) / (2 * math.pi)), "damping_ratio": float(-p.real / abs(p))}
                            for p in sorted(osc, key=abs)],
            "real_1_per_s": sorted(float(p.real) for p in poles[np.abs(poles.imag) <= 1e-9])},
    }
    return evaluation, failed


def _margin(m: Margin) -> dict[str, Any]:
    return {"gain_db": m.gain_db if math.isfinite(m.gain_db) else None, "gain_hz": m.gain_hz,
            "phase_deg": m.phase_deg if math.isfinite(m.phase_deg) else None, "phase_hz": m.phase_hz}


@dataclass(frozen=True)
class GlaDesign:
    """The law kept (``controller``, its ``evaluation``), every candidate tried and the design's time [s]."""

    controller: Controller
    evaluation: dict[str, Any]
    candidates: tuple[Candidate, ...]
    noise: float
    design_s: float
    hsv: np.ndarray
    plant_order: int
    plant_error_bound: float


def design_gla(ss, dt_s: float, plants: Plants, filt, controls, options: GlaOptions) -> GlaDesign:
    """Return the law of the module docstring for the continuous model ``ss`` (its controls ``controls``:
    the :class:`~machgust.scenario.controls.ControlSurface` entries it drives, in the model's order),
    discretised at ``dt_s`` [s], evaluated on ``plants``; ``filt`` the turbulence filter at unit σ_w.

    Raises
    ------
    ModelError
        When no candidate meets every goal (the message lists what the best one missed).
    """
    t0 = time.perf_counter()
    fd = plants.fd
    open_fd = dict(zip(fd.names, rms_under(plants.fd_w, plants.omega_fd, plants.phi_fd), strict=True))
    all_commands = [n for n, _ in ss.extra_inputs]
    chosen = [all_commands.index(f"delta_{c.name}_cmd_rad") for c in controls]
    n_s, n_c = len(options.sensors), len(controls)
    outputs = [*options.sensors, options.objective, *(f"delta_{c.name}_rad" for c in controls),
               *(f"delta_rate_{c.name}_rad_s" for c in controls)]
    d_lim = np.array([c.max_deflection_rad or options.default_limit_rad for c in controls])
    r_lim = np.array([c.max_rate_rad_s or c.actuator_omega_rad_s * (c.max_deflection_rad or options.default_limit_rad)
                      for c in controls])
    y_scale = np.r_[[open_fd[n] for n in outputs[: n_s + 1]], d_lim, r_lim]
    if np.any(y_scale <= 0):
        zero = [n for n, v in zip(outputs, y_scale, strict=True) if v <= 0]
        raise InputError(f"--sensors/--objective: {zero} have no open-loop response to the gust")
    a, b_e, b_u, c, d_u = design_plant(ss, filt, outputs, chosen)
    red = balanced_truncation(a, np.hstack([b_e * math.sqrt(math.pi), b_u * d_lim[None, :]]), c / y_scale[:, None],
                              np.hstack([np.zeros((len(outputs), 1)), d_u * d_lim[None, :] / y_scale[:, None]]),
                              tolerance=options.plant_tolerance)
    i_obj = fd.names.index(options.objective)
    ol = float(open_fd[options.objective])
    candidates: list[Candidate] = []
    for noise in options.noise_levels:
        ak, bk, ck = _lqg(red, n_s, n_c, noise)
        full = (ak, bk / y_scale[None, :n_s], d_lim[:, None] * ck)  # physical units
        stable_law = bool(np.all(np.linalg.eigvals(ak).real < 0))
        for order in options.controller_orders:
            if order >= ak.shape[0] or not stable_law:
                law = full
            else:
                r = balanced_truncation(*full, np.zeros((n_c, n_s)), order)
                law = (r.a, r.b, r.c)
            cmd = np.zeros((len(all_commands), law[0].shape[0]))
            cmd[chosen] = law[2]
            ctl = Controller.from_continuous(law[0], law[1], cmd, options.sensors, all_commands, dt_s)
            k_fd = ctl.frequency_response(plants.omega_fd)
            y_fd, _ = close_loop(plants.fd_w, plants.fd_u, k_fd, [fd.names.index(s) for s in ctl.sensors])
            ratio = float(rms_under(y_fd[:, i_obj : i_obj + 1], plants.omega_fd, plants.phi_fd)[0]) / ol
            failed = screen(ctl, plants, controls, options)
            candidates.append(Candidate(noise, ctl.order, ratio, tuple(failed), ctl, {}))
            if not failed or law is full:
                break
    # the full evaluation (python-control's margins, poles, limits) of the best screened laws in turn
    for cand in sorted(candidates, key=lambda c: (bool(c.failed), c.objective_ratio, c.order)):
        if cand.failed:
            break
        ev, failed = evaluate(cand.controller, plants, ss, controls, options)
        i = candidates.index(cand)
        candidates[i] = replace(cand, failed=tuple(failed), evaluation=ev)
        if not failed:
            return GlaDesign(cand.controller, ev, tuple(candidates), cand.noise, time.perf_counter() - t0,
                             red.hsv, red.a.shape[0], red.error_bound)
    best = min(candidates, key=lambda cand: (len(cand.failed), cand.objective_ratio))
    raise ModelError(f"gla: no law meets every goal; the closest (noise {best.noise:g}, order {best.order}) "
                     f"misses: {'; '.join(best.failed)}")
