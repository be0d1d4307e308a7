"""The closed loop of a controller on the aeroelastic plant: frequency responses, PSD rms, margins with
the loop broken at the actuator input, closed-loop poles, and the loop models the time domain runs.

Plant (per unit gust W_g at x = 0 and per rad of each command): either the frequency-domain method from
the GAF table (:func:`machgust.response.plant.plant_from_table`, no rational fit, the table's band only)
or the continuous state-space model (its whole band). With u = K(iω) S y (S picks the sensors):

    u = (I − K S P_u)⁻¹ K S P_w W_g,    y = P_w W_g + P_u u.

Margins, loop at a time: at each control's command with the other loops closed, the return ratio
L_i = −[M_ii + M_io (I − M_oo)⁻¹ M_oi], M = K S P_u (python-control's ``stability_margins`` on its
frequency data; with ``returnall`` every crossing). The margins reported are distances to instability
on the Nyquist plot: the gain margin the smallest |20 log10 g| over the phase crossovers (a gain
increase or decrease), the phase margin the smallest |180° + ∠L| (wrapped) over the gain crossovers;
stability itself is decided by the closed-loop poles of the continuous state-space loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import matrix_balance

from machgust.errors import InputError
from machgust.gla.controller import Controller
from machgust.response.frequency import trapezoid_weights
from machgust.timedomain.discrete import DiscreteModel
from machgust.timedomain.statespace import StateSpaceModel


def state_space_responses(ss: StateSpaceModel, omega) -> tuple[np.ndarray, np.ndarray]:
    """Return the continuous model's (P_w complex (n_ω, n_y) per unit gust at x = 0, zone delays included;
    P_u complex (n_ω, n_y, n_c) per rad of each command), through the eigen-decomposition of the balanced A."""
    omega = np.asarray(omega, float)
    a_bal, (scale, _) = matrix_balance(ss.a, permute=False, separate=True)
    lam, v = np.linalg.eig(a_bal)
    cv = (ss.c * scale[None, :]) @ v
    wb = np.linalg.solve(v, ss.b / scale[:, None])
    res = 1.0 / (1j * omega[:, None] - lam[None, :])  # (n_ω, n_x)
    n_z = ss.n_zones
    delay = np.exp(-1j * omega[:, None] * ss.zone_delays_s[None, :])
    pw = (res * (delay @ wb[:, :n_z].T)) @ cv.T + delay @ ss.d[:, :n_z].T
    pu = np.einsum("yk,wk,kc->wyc", cv, res, wb[:, n_z:]) + ss.d[None, :, n_z:]
    return pw, pu


def close_loop(pw: np.ndarray, pu: np.ndarray, k: np.ndarray, sensors: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Return the closed loop's (y per unit gust complex (n_ω, n_y), commands per unit gust (n_ω, n_c))
    for plant responses ``pw``, ``pu`` and controller K(iω) ``k`` (n_ω, n_c, n_s) on outputs ``sensors``."""
    n_c = pu.shape[2]
    m = np.eye(n_c)[None] - k @ pu[:, sensors, :]
    u = np.linalg.solve(m, k @ pw[:, sensors, None])[..., 0]
    return pw + np.einsum("wyc,wc->wy", pu, u), u


def rms_under(h: np.ndarray, omega: np.ndarray, phi_w: np.ndarray) -> np.ndarray:
    """Return each column's rms √∫|H|²Φ dω (trapezoidal) of FRFs ``h`` (n_ω, n) under the one-sided PSD Φ."""
    return np.sqrt(trapezoid_weights(omega) @ (np.abs(h) ** 2 * phi_w[:, None]))


@dataclass(frozen=True)
class Margin:
    """Margins of one loop: ``gain_db`` [dB] at ``gain_hz``, ``phase_deg`` at ``phase_hz`` (inf and None
    where the loop has no crossing of that kind)."""

    gain_db: float
    gain_hz: float | None
    phase_deg: float
    phase_hz: float | None


def return_ratios(pu: np.ndarray, k: np.ndarray, sensors: list[int], channels: list[int] | None = None) -> np.ndarray:
    """Return the return ratio L_i(iω) of each command i of ``channels`` (default all) with the loop broken
    there and the others closed (the module docstring), complex (n_channels, n_ω)."""
    m = k @ pu[:, sensors, :]  # (n_ω, n_c, n_c): command → command around the loop
    n_c = m.shape[1]
    out = []
    for i in range(n_c) if channels is None else channels:
        o = [j for j in range(n_c) if j != i]
        li = m[:, i, i]
        if o:
            moo, moi, mio = m[:, o][:, :, o], m[:, o, i][..., None], m[:, i, o][:, None, :]
            li = li + (mio @ np.linalg.solve(np.eye(n_c - 1)[None] - moo, moi))[:, 0, 0]
        out.append(-li)
    return np.array(out)


def screen_margins(ratios: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (gain margin [dB], phase margin [deg]) per loop, float (n_c,), from the crossings of the grid
    itself (linear interpolation between neighbouring points): a fast screen of :func:`loop_margins`."""
    gains, phases = [], []
    for li in ratios:
        mag = np.log(np.abs(li))
        cross = np.flatnonzero(np.sign(mag[1:]) != np.sign(mag[:-1]))
        f = mag[cross] / (mag[cross] - mag[cross + 1])
        ang = np.angle(li[cross] * (li[cross + 1] / li[cross]) ** f, deg=True)
        phases.append(float(np.min(np.abs((ang + 360.0) % 360.0 - 180.0))) if cross.size else math.inf)
        im = li.imag
        cross = np.flatnonzero(np.sign(im[1:]) != np.sign(im[:-1]))
        f = im[cross] / (im[cross] - im[cross + 1])
        re = li.real[cross] + f * (li.real[cross + 1] - li.real[cross])
        neg = re < 0
        gains.append(float(np.min(np.abs(20.0 * np.log10(-re[neg])))) if np.any(neg) else math.inf)
    return np.array(gains), np.array(phases)


def loop_margins(pu: np.ndarray, k: np.ndarray, sensors: list[int], omega: np.ndarray,
                 channels: list[int] | None = None) -> list[Margin]:
    """Return the :class:`Margin` of each command of ``channels`` (default all) with the loop broken there and
    the others closed (the module docstring), from frequency data on ``omega`` [rad/s]
    (``control.stability_margins``)."""
    import control

    out = []
    for li in return_ratios(pu, k, sensors, channels):
        gm, pm, _, wpc, wgc, _ = control.stability_margins(control.frd(li, omega), returnall=True)
        gm, pm, wpc, wgc = (np.atleast_1d(np.asarray(x, float)) for x in (gm, pm, wpc, wgc))
        g_db = np.abs(20.0 * np.log10(gm[np.isfinite(gm) & (gm > 0)])) if gm.size else np.zeros(0)
        p_deg = np.abs((pm[np.isfinite(pm)] + 180.0) % 360.0 - 180.0) if pm.size else np.zeros(0)
        gi = int(np.argmin(g_db)) if g_db.size else None
        pi = int(np.argmin(p_deg)) if p_deg.size else None
        wg = wpc[np.isfinite(gm) & (gm > 0)] if gm.size else np.zeros(0)
        wp = wgc[np.isfinite(pm)] if pm.size else np.zeros(0)
        out.append(Margin(float(g_db[gi]) if gi is not None else math.inf,
                          float(wg[gi] / (2 * math.pi)) if gi is not None else None,
                          float(p_deg[pi]) if pi is not None else math.inf,
                          float(wp[pi] / (2 * math.pi)) if pi is not None else None))
    return out


def _pick(ss: StateSpaceModel, ctl: Controller) -> tuple[list[int], int]:
    missing = [s for s in ctl.sensors if s not in ss.output_names]
    if missing:
        raise InputError(f"--controller: sensors {missing} are not outputs of the model")
    inputs = [n for n, _ in ss.extra_inputs]
    if list(ctl.commands) != inputs:
        raise InputError(f"--controller: commands {list(ctl.commands)} are not the model's command inputs {inputs}")
    return [ss.output_names.index(s) for s in ctl.sensors], ss.n_zones


def closed_loop_state_space(ss: StateSpaceModel, ctl: Controller) -> StateSpaceModel:
    """Return the continuous closed loop: states [plant, controller], inputs the zone gusts, outputs the
    plant's then the commands ``delta_<name>_cmd_rad``."""
    s, n_z = _pick(ss, ctl)
    bu, du = ss.b[:, n_z:], ss.d[:, n_z:]
    cs, dsz, dsu = ss.c[s], ss.d[s, :n_z], du[s]
    a = np.block([[ss.a, bu @ ctl.c], [ctl.b @ cs, ctl.a + ctl.b @ dsu @ ctl.c]])
    b = np.vstack([ss.b[:, :n_z], ctl.b @ dsz])
    c = np.block([[ss.c, du @ ctl.c], [np.zeros((len(ctl.commands), ss.a.shape[0])), ctl.c]])
    d = np.vstack([ss.d[:, :n_z], np.zeros((len(ctl.commands), n_z))])
    return replace(ss, a=a, b=b, c=c, d=d, state_names=ss.state_names + tuple(f"k_{i + 1}" for i in range(ctl.order)),
                   output_names=ss.output_names + ctl.commands,
                   output_units=ss.output_units + ("rad",) * len(ctl.commands), controls=())


def closed_loop_discrete(dm: DiscreteModel, ctl: Controller, *, external_commands: bool = False) -> DiscreteModel:
    """Return the sampled closed loop of the discrete model ``dm`` and the controller's discrete form (same
    step; the module docstring of :mod:`machgust.gla.controller`): outputs the plant's then the law's
    commands. Inputs: the gust, and every other input of ``dm`` except the commands; with
    ``external_commands`` the commands too, added to the law's (the co-simulation block, whose elevator
    also follows JSBSim's; an FMU whose host has its own pilot or flight control), and the law's commands
    are then the outputs ``law_<command>`` (distinct from the inputs of the same command)."""
    if abs(dm.dt_s - ctl.dt_s) > 1e-12 * dm.dt_s:
        raise InputError(f"--controller: its step {ctl.dt_s:g} s differs from the model's {dm.dt_s:g} s")
    missing = [s for s in ctl.sensors if s not in dm.output_names]
    if missing:
        raise InputError(f"--controller: sensors {missing} are not outputs of the model")
    cmds = [n for n in dm.input_names if n.startswith("delta_") and n.endswith("_cmd_rad")]
    if list(ctl.commands) != cmds:
        raise InputError(f"--controller: commands {list(ctl.commands)} are not the model's command inputs {cmds}")
    s = [dm.output_names.index(n) for n in ctl.sensors]
    n_t = dm.n_zones  # the zone taps, then the other inputs in input_names[1:] order
    cols = [n_t + dm.input_names.index(n) - 1 for n in ctl.commands]
    keep = [j for j in range(dm.b.shape[1]) if external_commands or j not in cols]
    bu, du = dm.b[:, cols], dm.d[:, cols]
    bk, dk = dm.b[:, keep], dm.d[:, keep]
    a = np.block([[dm.a, bu @ ctl.c], [ctl.bd @ dm.c[s], ctl.ad + ctl.bd @ du[s] @ ctl.c]])
    b = np.vstack([bk, ctl.bd @ dk[s]])
    c = np.block([[dm.c, du @ ctl.c], [np.zeros((len(ctl.commands), dm.n_states)), ctl.c]])
    d = np.vstack([dk, np.zeros((len(ctl.commands), len(keep)))])
    names = [(n, u) for n, u in zip(dm.input_names, dm.input_units, strict=True)
             if external_commands or n not in ctl.commands]
    law = tuple(f"law_{n}" for n in ctl.commands) if external_commands else ctl.commands
    return DiscreteModel(dm.dt_s, a, b, c, d, dm.zone_delay_samples.copy(), tuple(n for n, _ in names),
                         tuple(u for _, u in names), dm.output_names + law,
                         dm.output_units + ("rad",) * len(ctl.commands),
                         dm.state_names + tuple(f"k_{i + 1}" for i in range(ctl.order)))
