"""Time-domain runs of a time model: turbulence records with their rms checked against the
frequency-domain method, user gust histories and 1−cos discrete gusts."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from machgust.errors import InputError
from machgust.response.frequency import ResponseStats
from machgust.response.psd import analyse_psd
from machgust.scenario.loader import Scenario
from machgust.timedomain.model import BEYOND_GAF_WARN, FIT_RMS_TOLERANCE, TimeModel
from machgust.timedomain.timeseries import Record, rms_interval

log = logging.getLogger(__name__)


class HasStats(Protocol):
    """A frequency-domain result the time-domain check compares with: a :class:`PsdAnalysis`, or the
    closed-loop statistics of a control law."""

    @property
    def stats(self) -> ResponseStats: ...


def exact_spectrum_rms(tm: TimeModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return each output's rms and statistical bandwidth B_e [Hz] under the exact spectrum
    (continuous model, zone delays included), integrated to the Nyquist frequency of dt, and the
    fraction of that variance from above the end of the GAF table (where the model extrapolates
    its rational fit; :data:`BEYOND_GAF_WARN`)."""
    from machgust.gust.spectra import turbulence_psd

    ss, turb = tm.continuous, tm.turbulence
    omega = np.geomspace(1e-3, math.pi / tm.dt_s, 3000)
    h = ss.frequency_response(omega)
    phi = turbulence_psd(turb.spectrum, omega, turb.sigma_w_mps, turb.scale_m, ss.velocity_mps)
    g = np.abs(h) ** 2 * phi[:, None] * 2 * math.pi  # per Hz
    f = omega / (2 * math.pi)
    var = np.trapezoid(g, f, axis=0)
    band = var**2 / np.maximum(np.trapezoid(g**2, f, axis=0), 1e-300)
    inside = f <= tm.gaf_top_hz
    beyond = 1.0 - np.trapezoid(g[inside], f[inside], axis=0) / np.maximum(var, 1e-300)
    beyond[var == 0.0] = 0.0  # outputs the gust does not reach (a command's δ without a law in the loop)
    return np.sqrt(var), band, np.clip(beyond, 0.0, 1.0)


def warn_beyond_gaf(tm: TimeModel, names: Sequence[str], beyond: np.ndarray) -> None:
    for name, frac in zip(names, beyond, strict=True):
        if frac > BEYOND_GAF_WARN:
            log.warning("%s: %.0f %% of its time-domain variance lies above %.3g Hz, beyond the GAF table, where "
                        "the rational fit is extrapolated (unchecked); `machgust psd` stops at the table and leaves "
                        "that band out", name, 100 * frac, tm.gaf_top_hz)


def frequency_domain_check(psd: HasStats, names: Sequence[str], rms_time: np.ndarray, bandwidth_hz: np.ndarray,
                           duration_s: float, tolerance: float = FIT_RMS_TOLERANCE) -> dict[str, dict[str, Any]]:
    """Return, per output that ``psd`` (a :class:`~machgust.response.psd.PsdAnalysis` of the same scenario)
    also computes, the record's rms against the frequency-domain rms: ``rms_frequency_domain`` (exactly
    the psd value), ``ratio_frequency_domain`` and ``within_frequency_domain`` (the record's rms inside
    its 95 % interval around the frequency-domain rms, widened by ``tolerance``, the fit's stated rms
    tolerance)."""
    fd_rms = dict(zip(psd.stats.names, np.asarray(psd.stats.rms, float), strict=True))
    out: dict[str, dict[str, Any]] = {}
    for i, nm in enumerate(names):
        if nm not in fd_rms:
            continue
        ref = float(fd_rms[nm])
        lo_rms, hi_rms = rms_interval(np.array([ref]), np.asarray(bandwidth_hz)[i : i + 1], duration_s)
        lo, hi = float(lo_rms[0]) * (1.0 - tolerance), float(hi_rms[0]) * (1.0 + tolerance)
        out[nm] = {"rms_frequency_domain": ref,
                   "ratio_frequency_domain": float(rms_time[i] / ref) if ref > 0 else None,
                   "ci95_frequency_domain": [lo, hi],
                   "within_frequency_domain": bool(lo <= rms_time[i] <= hi)}
    return out




@dataclass(frozen=True)
class Simulation:
    """One time-domain run of a :class:`~machgust.timedomain.model.TimeModel`.

    Attributes
    ----------
    kind : ``"turbulence"``, ``"gust-csv"``, ``"control-csv"`` or ``"discrete-gust"``.
    model : the time model that ran. ``record``: t (n,) [s], the gust w (n,) at x = 0 [m/s] and the
        outputs y (n, n_y) in the units of ``model.discrete.output_units``.
    summary : the ``simulate`` command's JSON-able result (keys documented in docs/cli.md), without
        ``log`` and ``wall_s``.
    seed : the Generator's seed (turbulence), else None. ``x0``, ``w_history``: the state and the gust
        history at the record's first sample (what a log needs to replay it); ``segment_starts``: the
        first sample of each discrete gust. ``other``: the inputs after the gust (the control commands
        [rad], ``model.discrete.input_names[1:]``), float (n, n_other), None when all were zero.
    """

    kind: str
    model: TimeModel
    record: Record
    summary: dict[str, Any]
    seed: int | None = None
    x0: np.ndarray | None = None
    w_history: np.ndarray | None = None
    segment_starts: tuple[int, ...] = (0,)
    other: np.ndarray | None = None

    @property
    def names(self) -> tuple[str, ...]:
        """The outputs' names, in the columns of ``record.y``."""
        return tuple(self.model.discrete.output_names)

    def rms(self, name: str) -> float:
        """Return the record's rms of output ``name`` (its unit)."""
        return float(np.sqrt(np.mean(self.record.y[:, self._column(name)] ** 2)))

    def peak(self, name: str) -> float:
        """Return the record's largest magnitude of output ``name``."""
        return float(np.abs(self.record.y[:, self._column(name)]).max())

    def check(self, name: str) -> FrequencyDomainCheck:
        """Return the record's rms of ``name`` against the frequency-domain method (turbulence runs)."""
        o = self.summary.get("outputs", {}).get(name)
        if o is None or "rms_frequency_domain" not in o:
            raise InputError(f"{name}: no frequency-domain check for this output "
                             f"(a turbulence run checks: {', '.join(self._checked())})")
        return FrequencyDomainCheck(o["rms_time"], o["rms_frequency_domain"], o["ratio_frequency_domain"],
                                    tuple(o["ci95_frequency_domain"]), o["within_frequency_domain"])

    def _checked(self) -> list[str]:
        return [n for n, o in self.summary.get("outputs", {}).items() if "rms_frequency_domain" in o]

    def _column(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise InputError(f"{name}: not an output; the outputs are {', '.join(self.names)}") from None


@dataclass(frozen=True)
class FrequencyDomainCheck:
    """A record's rms against the frequency-domain rms (Mach-box GAFs, no rational fit).

    ``ci95`` is the record's 95 % interval around ``rms_frequency_domain`` for its length and the output's
    statistical bandwidth, widened by the fit's stated tolerance; ``within``: the record inside it.
    """

    rms_time: float
    rms_frequency_domain: float
    ratio: float | None
    ci95: tuple[float, float]
    within: bool


def simulate_turbulence_record(tm: TimeModel, scenario: Scenario, *, duration_s: float, seed: int,
                               turbulence_model: str = "fitted",
                               frequency_domain: HasStats | None = None) -> Simulation:
    """Return a stationary turbulence run of ``duration_s`` [s] with its rms checks.

    ``turbulence_model``: ``"fitted"`` (the rational von Kármán filter), ``"mil"`` (MIL-HDBK-1797's
    3rd-order filter) or ``"synthesis"`` (random phases on the exact spectrum). ``frequency_domain``: the
    scenario's PSD analysis if already computed (else computed here) for the frequency-domain check.
    """
    from machgust.gust.turbulence import discretize_filter, synthesize_turbulence, turbulence_filter
    from machgust.timedomain.gust_batch import simulate_gust_record
    from machgust.timedomain.timeseries import (
        joint_system,
        simulate_turbulence,
        stationary_rms,
        statistical_bandwidth_hz,
        turbulence_start,
    )

    if not (math.isfinite(duration_s) and duration_s > 0):
        raise InputError(f"--duration-s: {duration_s} must be > 0")
    if turbulence_model not in TURBULENCE_MODELS:
        raise InputError(f"--turbulence-model: {turbulence_model!r} is not one of {', '.join(TURBULENCE_MODELS)}")
    dm, turb = tm.discrete, tm.turbulence
    names = dm.output_names
    n = int(round(duration_s / dm.dt_s))
    rng = np.random.default_rng(seed)
    kind = ("dryden" if turb.spectrum == "dryden" else
            ("von_karman_mil" if turbulence_model == "mil" else "von_karman"))
    u_inf = scenario.flight.velocity_mps
    t_sim = time.perf_counter()
    if turbulence_model == "synthesis":
        # Exact spectrum, random phases; the model starts at rest 60 s before the record.
        lead = int(round(60.0 / dm.dt_s))
        w_all = synthesize_turbulence(turb.spectrum, turb.sigma_w_mps, turb.scale_m, u_inf, dm.dt_s, lead + n, rng)
        _, x_lead = simulate_gust_record(dm, w_all[:lead], np.zeros(dm.n_states))
        hist = w_all[lead - dm.history : lead].copy()
        w = w_all[lead:]
        y, _ = simulate_gust_record(dm, w, x_lead, hist)
        rec = Record(np.arange(n) * dm.dt_s, w, y)
        x0 = x_lead
        rms_p, band, beyond = exact_spectrum_rms(tm)
        rms_e = rms_p
    else:
        filt = discretize_filter(turbulence_filter(kind, turb.sigma_w_mps, turb.scale_m, u_inf), dm.dt_s)
        js = joint_system(dm, filt)
        rec = simulate_turbulence(dm, filt, js, n, rng)
        x0, hist = turbulence_start(js, seed)
        rms_p, band = stationary_rms(js), statistical_bandwidth_hz(js, dm.dt_s)
        rms_e, _, beyond = exact_spectrum_rms(tm)
    t_sim = time.perf_counter() - t_sim
    rms_t = np.sqrt(np.mean(rec.y**2, axis=0))
    lo, hi = rms_interval(rms_p, band, n * dm.dt_s)
    fd = frequency_domain_check(frequency_domain or analyse_psd(scenario), names, rms_t, band, n * dm.dt_s)
    summary: dict[str, Any] = {
        "dt_s": dm.dt_s, "dt_reason": tm.dt_reason, "seed": seed, "model_sha256": dm.digest(),
        "samples": n,
        "sigma_w_mps": turb.sigma_w_mps, "scale_m": turb.scale_m, "spectrum": turb.spectrum,
        "turbulence_model": turbulence_model,
        "simulation_s": t_sim,
        "outputs": {
            nm: {"unit": u, "rms_time": float(rms_t[i]), "rms_psd": float(rms_p[i]), "rms_psd_exact": float(rms_e[i]),
                 "ratio": float(rms_t[i] / rms_p[i]) if rms_p[i] > 0 else None,
                 "ci95": [float(lo[i]), float(hi[i])], "within": bool(lo[i] <= rms_t[i] <= hi[i]),
                 "peak": float(np.abs(rec.y[:, i]).max()), "beyond_gaf_fraction": float(beyond[i]), **fd.get(nm, {})}
            for i, (nm, u) in enumerate(zip(names, dm.output_units, strict=True))
        },
        "gaf_top_hz": tm.gaf_top_hz,
    }
    warn_beyond_gaf(tm, names, beyond)
    return Simulation("turbulence", tm, rec, summary, seed=seed, x0=x0, w_history=hist)


TURBULENCE_MODELS = ("fitted", "mil", "synthesis")


def simulate_gust_history(tm: TimeModel, t_s: np.ndarray, w_mps: np.ndarray, *, dt_reason: str,
                          commands: np.ndarray | None = None, option: str = "--gust-csv") -> Simulation:
    """Return the run of the time model on a gust history w(t) [m/s] at x = 0 and, with ``commands``
    (float (n, n_other) in the order of ``input_names[1:]``, [rad]), the control commands, each held
    over its step (zero-order hold), sampled at the model's step. ``option`` names the input in errors."""
    from machgust.timedomain.discrete import Stepper

    dm = tm.discrete
    t, w = np.asarray(t_s, float), np.asarray(w_mps, float)
    if abs((t[1] - t[0]) - dm.dt_s) > 1e-9 * dm.dt_s:
        raise InputError(f"{option}: its step {t[1] - t[0]:g} s differs from --dt-s {dm.dt_s:g} s")
    y = Stepper(dm).run(w, commands)
    summary: dict[str, Any] = {
        "dt_s": dm.dt_s, "dt_reason": dt_reason, "seed": None, "model_sha256": dm.digest(),
        "samples": int(w.size), "outputs": {
            n: {"unit": u, "peak": float(np.abs(y[:, i]).max()), "rms_time": float(np.sqrt(np.mean(y[:, i] ** 2)))}
            for i, (n, u) in enumerate(zip(dm.output_names, dm.output_units, strict=True))}}
    kind = "gust-csv" if commands is None else "control-csv"
    if commands is not None:
        summary["commands"] = {n: {"unit": "rad", "peak": float(np.abs(commands[:, i]).max())}
                               for i, n in enumerate(dm.input_names[1:])}
    return Simulation(kind, tm, Record(np.arange(w.size) * dm.dt_s, w, y), summary, other=commands)


def simulate_discrete_gusts(tm: TimeModel, scenario: Scenario, gradients_m: Sequence[float] | None = None,
                            ) -> Simulation:
    """Return the runs of CS-25.341 1−cos gusts (F_g = 1) of gradient distances H [m], one after the other
    (default: the regulation's sweep, 30…350 ft), each followed by 3 s of response."""
    from machgust.gust.discrete import design_gust_velocity, gust_gradients_m, one_minus_cosine
    from machgust.scenario.schema import FT
    from machgust.timedomain.discrete import Stepper

    hs = gust_gradients_m() if gradients_m is None else np.asarray(gradients_m, float)
    if hs.size == 0 or not np.all(np.isfinite(hs) & (hs > 0)):
        raise InputError(f"--discrete-gust: gradient distances must be > 0 (got {hs.tolist()})")
    dm, u = tm.discrete, scenario.flight.velocity_mps
    peaks: list[dict[str, Any]] = []
    ws: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    starts: list[int] = []
    for h in hs:
        uds = design_gust_velocity(scenario.flight.altitude_m, 1.0, float(h))
        length = 2 * h / u + 3.0  # the gust, then 3 s of response
        t = np.arange(int(length / dm.dt_s)) * dm.dt_s
        w = one_minus_cosine(t, float(h), uds, u)
        y = Stepper(dm).run(w)
        starts.append(sum(len(x) for x in ws))
        ws.append(w)
        ys.append(y)
        peaks.append({"h_ft": float(h / FT), "u_ds_mps": uds,
                      "peak": {n: float(np.abs(y[:, i]).max()) for i, n in enumerate(dm.output_names)}})
    w_all = np.concatenate(ws)
    record = Record(np.arange(w_all.size) * dm.dt_s, w_all, np.concatenate(ys))
    summary = {"dt_s": dm.dt_s, "dt_reason": tm.dt_reason, "seed": None, "model_sha256": dm.digest(),
               "discrete_gusts": peaks, "f_g": 1.0}
    return Simulation("discrete-gust", tm, record, summary, segment_starts=tuple(starts))
