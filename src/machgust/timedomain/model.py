"""The time model of a scenario: the GAF table fitted by rational functions into a state-space model,
discretised exactly at a step chosen from its band.

Seed eq. (16)'s generalized aerodynamic forces Q(ik), tabulated by the Mach box, are approximated by
Roger's form (or minimum-state) so that the equations of motion become a linear state-space model.
"""

from __future__ import annotations

import copyreg
import hashlib
import io
import logging
import math
import pickle
import threading
import time
import types
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from machgust.aero.table import AeroTable
from machgust.errors import InputError, ModelError
from machgust.gust.section import TurbulenceSpec, scenario_turbulence
from machgust.scenario.loader import Scenario
from machgust.timedomain.discrete import DiscreteModel
from machgust.timedomain.statespace import DEFAULT_LAGS, StateSpaceModel, require_gust_fit

BEYOND_GAF_WARN = 0.10  # warn when more of an output's time-domain variance lies beyond the GAF table


FIT_METHODS = ("roger", "roger-minimax", "minimum-state")


FIT_RMS_TOLERANCE = 0.02
"""The time model's stated tolerance on rms against the frequency-domain method (Mach-box GAFs, no
rational fit): the record's 95 % interval around the frequency-domain rms is widened by it."""


@dataclass(frozen=True)
class TimeModel:
    """Everything a time-domain run needs, built once from a scenario.

    Attributes
    ----------
    continuous : the continuous state-space model (its ``table`` the GAF table it was fitted to, ``fit``
        the rational fit, ``method`` its kind, ``b_ref_m`` [m] its reference length). ``discrete``: its
        exact discretisation at ``dt_s`` [s].
    turbulence : the scenario's turbulence (σ_w, L, spectrum). ``gaf_top_hz``: where the GAF table ends
        [Hz] (the fit is checked up to here and extrapolated beyond). ``dt_reason``: why this step.
    """

    continuous: StateSpaceModel
    discrete: DiscreteModel
    turbulence: TurbulenceSpec
    dt_s: float
    gaf_top_hz: float  # where the GAF table ends: the fit is checked up to here, extrapolated beyond
    dt_reason: str = "given"
    method: str = "roger"
    b_ref_m: float = 1.0


#: Time models built in this process, by the content of the scenario and the options (the last few), and
#: their continuous parts (the last few): the commands of one script or session on the same scenario
#: build it once, and once more only to discretise it at another step.
MEMO_SIZE = 4
_Memo = OrderedDict[str, tuple[Any, list[logging.LogRecord]]]
_memo: _Memo = OrderedDict()  # whole time models
_continuous_memo: _Memo = OrderedDict()  # their continuous parts
_memo_lock = threading.Lock()


class _Capture(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


def build_time_model(scenario: Scenario, *, dt_s: float | None = 0.005, method: str = "roger",
                     n_lags: int = DEFAULT_LAGS, n_zones: int | None = None,
                     zone_split: str = "entering", gust_fit: str = "taps", reuse: bool = True) -> TimeModel:
    """Return the continuous and discrete aeroelastic models of ``scenario`` (needs [structure]).

    ``dt_s`` None: the step is chosen from the scenario's band (:func:`machgust.timedomain.timestep.choose_dt`).
    ``gust_fit``: how the gust columns are carried (:data:`~machgust.timedomain.statespace.GUST_FITS`).
    ``reuse``: return the model this process last built from an equal scenario with the same options and
    the same BLAS thread counts (the build is deterministic for those; its warnings are logged again), and
    at another step discretise the continuous model it last built with those options; else build afresh."""
    fit_opts = (method, n_lags, n_zones, zone_split, gust_fit)

    def discretised() -> TimeModel:
        cont = _memoized(_continuous_memo, _memo_key(scenario, fit_opts) if reuse else None,
                         lambda: _build_continuous(scenario, *fit_opts))
        return _discretised(scenario, dt_s, cont)

    return _memoized(_memo, _memo_key(scenario, (dt_s, *fit_opts)) if reuse else None, discretised)


class _KeyPickler(pickle.Pickler):
    """Pickles a scenario for its memo key: its read-only tables (``Scenario.extra``) as plain dicts."""

    dispatch_table = copyreg.dispatch_table.copy()
    dispatch_table[types.MappingProxyType] = lambda m: (dict, (dict(m),))


def _memo_key(scenario: Scenario, opts: tuple) -> str | None:
    """Return the memo key of a build from ``scenario`` with ``opts`` (None if the scenario does not pickle)."""
    from machgust.timedomain._blas import _openblas_handles

    try:
        threads = tuple(int(get()) for _, get in _openblas_handles())  # the build's last bits depend on them
        buf = io.BytesIO()
        _KeyPickler(buf, protocol=5).dump((scenario, opts, threads))
        return hashlib.sha256(buf.getvalue()).hexdigest()
    except (pickle.PicklingError, TypeError, AttributeError):
        return None


def _memoized(memo: _Memo, key: str | None, build: Callable[[], Any]) -> Any:
    """Return the value ``memo`` keeps under ``key`` (its build's warnings logged again), else ``build()``,
    kept there with the warnings it logged (the last :data:`MEMO_SIZE`); ``key`` None: just build."""
    if key is not None:
        with _memo_lock:
            hit = memo.get(key)
            if hit is not None:
                memo.move_to_end(key)
        if hit is not None:
            for record in hit[1]:
                logging.getLogger(record.name).handle(record)
            return hit[0]
    capture = _Capture()
    root = logging.getLogger("machgust")
    root.addHandler(capture)
    try:
        value = build()
    finally:
        root.removeHandler(capture)
    if key is not None:
        with _memo_lock:
            memo[key] = (value, capture.records)
            while len(memo) > MEMO_SIZE:
                memo.popitem(last=False)
    return value


@dataclass(frozen=True)
class _Continuous:
    """The part of a time model that does not depend on the step."""

    model: StateSpaceModel
    turbulence: TurbulenceSpec
    gaf_top_hz: float
    method: str
    b_ref_m: float


def _build_continuous(scenario: Scenario, method: str, n_lags: int, n_zones: int | None, zone_split: str,
                      gust_fit: str) -> _Continuous:
    from machgust.aero.coefficients import aero_from_scenario
    from machgust.aero.gaf import default_k, warn_box_band
    from machgust.aero.table import GustZones, aero_table, default_zone_count
    from machgust.response.stability import require_statically_stable, static_stability
    from machgust.structure.modes import NO_STRUCTURE_HINT, scenario_modal_model
    from machgust.timedomain.statespace import build_state_space

    if scenario.structure is None:
        raise InputError(f"{scenario.source}: no [structure] section; the state-space model needs modes: "
                         f"{NO_STRUCTURE_HINT}")
    if n_lags < 1:
        raise InputError(f"--lags: {n_lags} must be ≥ 1")
    require_gust_fit(gust_fit)  # before the aerodynamics, not after
    fl, ref = scenario.flight, scenario.reference
    model = scenario_modal_model(scenario)
    setup = aero_from_scenario(scenario)
    require_statically_stable(static_stability(setup, ref, model.x_cg_m))
    k = default_k(float(model.freq_hz.max()), ref.b_ref_m, fl.velocity_mps,
                  max_frequency_hz=scenario.aero.max_frequency_hz)
    warn_box_band(setup, float(k[-1]), ref.b_ref_m)
    grid = setup.grid
    length = max(p.x_max for p in grid.panels) - grid.x0
    nz = default_zone_count(length, ref.b_ref_m, float(k[-1])) if n_zones is None else int(n_zones)
    if grid.x0 < 0:
        raise InputError("surfaces: the gust is referenced to x = 0; put the foremost leading edge at x ≥ 0")
    table = aero_table(setup, model, k, GustZones.uniform(grid.x0, grid.x0 + length, nz), fl.dynamic_pressure_pa,
                       split=zone_split, controls=scenario.controls)
    ss = build_state_space(model, table, b_ref_m=ref.b_ref_m, velocity_mps=fl.velocity_mps, method=method,
                           n_lags=n_lags, controls=scenario.controls, gust=gust_fit)
    if not ss.is_stable():
        worst = ss.poles()[np.argmax(ss.poles().real)]
        others = " or ".join(f"--method {m}" for m in FIT_METHODS if m != method)
        raise ModelError(f"state space: the fitted model is unstable (pole {worst.real:.3g}{worst.imag:+.3g}i 1/s, "
                         f"{abs(worst.imag) / (2 * math.pi):.3g} Hz) although the aeroelastic roots are checked "
                         f"stable by `machgust psd`; try --lags with one more or one fewer than {n_lags}, or {others}")
    top_hz = float(k[-1]) * fl.velocity_mps / (2 * math.pi * ref.b_ref_m)
    return _Continuous(ss, scenario_turbulence(scenario), top_hz, method, ref.b_ref_m)


def _discretised(scenario: Scenario, dt_s: float | None, cont: _Continuous) -> TimeModel:
    from machgust.timedomain.statespace import discretize

    turb, ss = cont.turbulence, cont.model
    reason = "given (--dt-s)"
    if dt_s is None:
        from machgust.gust.turbulence import turbulence_filter
        from machgust.timedomain.timestep import choose_dt

        kind = "dryden" if turb.spectrum == "dryden" else "von_karman"
        choice = choose_dt(ss, turbulence_filter(kind, turb.sigma_w_mps, turb.scale_m, scenario.flight.velocity_mps))
        dt_s, reason = choice.dt_s, choice.reason
    return TimeModel(ss, discretize(ss, dt_s), turb, float(dt_s), cont.gaf_top_hz, reason, cont.method, cont.b_ref_m)


def compare_fits(table: AeroTable, roger_lags: int = 4) -> dict[str, Any]:
    """Return Roger (``roger_lags`` optimised lags) against the smallest minimum-state fit that
    reaches the same max error, on the generalized-force rows of ``table`` (modes + gust zones)."""
    from machgust.timedomain import rfa

    n_h = table.n_modes
    q = table.q[:, :n_h, : n_h + table.n_zones]
    q = q / np.abs(q).max()
    zone = np.r_[np.zeros(n_h, bool), np.ones(q.shape[2] - n_h, bool)]
    w = rfa.Weights(per_element=rfa.relative_element_weights(q))
    t0 = time.perf_counter()
    roger = rfa.fit_roger(q, table.k, n_lags=roger_lags, optimize_lags=True, weights=w, no_a2=zone, no_a1=zone)
    t1 = time.perf_counter()
    try:
        ms = rfa.minimum_state_for_target(q, table.k, roger.errors.max_rel_error, max_states=roger.n_aero_states,
                                          weights=w, no_a2=zone, no_a1=zone)
        ms_out: dict[str, Any] = {"states": ms.n_aero_states, "max_rel_error": ms.errors.max_rel_error}
    except ModelError as exc:
        ms_out = {"states": None, "max_rel_error": None, "problem": str(exc)}
    t2 = time.perf_counter()
    q_fit = rfa.evaluate(roger, table.k)
    matrix_err = float(np.abs(q_fit - q).max() / np.abs(q).max())
    return {"rows": "generalized forces", "roger": {"lags": roger_lags, "states": roger.n_aero_states,
                                                    "max_rel_error": roger.errors.max_rel_error,
                                                    "max_error_rel_matrix": matrix_err,
                                                    "heuristic_max_rel_error": roger.heuristic_errors.max_rel_error,
                                                    "fit_s": t1 - t0},
            "minimum_state": {**ms_out, "search_s": t2 - t1}}


def fit_summary(tm: TimeModel, *, compare: bool = False) -> dict[str, Any]:
    """Return the ``fit`` command's JSON-able result for a time model: the lags, the state count, the fit's
    errors per element (fitted rows and the aircraft's GAFs with the gust zones' delays), stability and poles;
    with ``compare``, Roger with 4 lags against the smallest minimum-state fit reaching its error."""
    from machgust.timedomain.statespace import gaf_element_errors

    ss = tm.continuous
    fit = ss.fit
    n_h = ss.table.n_modes
    e = fit.errors.element_max
    q = ss.table.q[:, :n_h, : n_h + ss.table.n_zones]
    assert ss.aero is not None  # build_time_model keeps its fitted aerodynamics
    # The realisation itself (its gust columns: zones or the tap line), in the table's layout.
    q_fit = ss.aero.table_transfer(ss.table, ss.table.k, tm.b_ref_m, ss.velocity_mps)[:, :n_h, : n_h + ss.table.n_zones]
    e_gaf = gaf_element_errors(q, q_fit, ss.table.k, ss.table.zones.x_ref_m, tm.b_ref_m, n_h)
    taps = ss.aero.taps
    poles = ss.poles()
    return {
        "method": tm.method,
        "lags": np.asarray(fit.lags).tolist(),
        "n_states": int(ss.a.shape[0]),
        "n_aero_states": int(ss.a.shape[0] - (2 * n_h - 1) - 2 * ss.table.n_controls),
        "gust_zones": int(ss.zone_delays_s.size),
        "gust_fit": "zones" if taps is None else "taps",
        "gust_rows_max_rel_error": None if taps is None else float(taps.errors.max()),
        "max_rel_error": fit.errors.max_rel_error,
        "rms_rel_error": fit.errors.rms_rel_error,
        "elements": [{"i": i, "j": j, "max_rel_error": float(e[i, j])} for i in range(e.shape[0])
                     for j in range(e.shape[1])],
        "gaf_max_rel_error": float(e_gaf.max()),
        "gaf_elements": [{"i": i, "j": j, "max_rel_error": float(e_gaf[i, j])} for i in range(n_h)
                         for j in range(n_h + 1)],
        "stable": ss.is_stable(),
        "poles": [{"freq_hz": float(abs(p) / (2 * math.pi)), "damping_ratio": float(-p.real / abs(p))}
                  for p in sorted(poles[poles.imag > 1e-6], key=abs)],
        "comparison": compare_fits(ss.table) if compare else None,
        "controls": control_fit_errors(tm),
    }


def control_fit_errors(tm: TimeModel) -> list[dict[str, Any]]:
    """Return per control the realised fit's errors (:func:`machgust.timedomain.controls.realisation_errors`):
    ``gaf_max_rel_error`` of its column Q_hδ over the generalized forces, ``load_max_rel_error`` over the
    load rows (each element relative to its own max over k), and ``hinge_max_rel_error`` of its hinge
    row, every column, relative to the row's largest element; empty without controls."""
    from machgust.timedomain.controls import realisation_errors

    ss = tm.continuous
    tab = ss.table
    if not tab.n_controls or ss.aero is None:
        return []
    e = realisation_errors(ss.aero, tab, tm.b_ref_m, ss.velocity_mps)
    n_h, n_l = tab.n_modes, len(tab.load_names)
    # The hinge rows, their zones summed with their delays into one gust column (the tap line carries
    # only that sum).
    from machgust.timedomain.statespace import zones_summed

    hinge, fit_h = (zones_summed(m[:, tab.hinge_rows], tab.k, tab.zones.x_ref_m, tm.b_ref_m, tab.zone_columns)
                    for m in (tab.q, ss.aero.table_transfer(tab, tab.k, tm.b_ref_m, ss.velocity_mps)))
    row_err = np.abs(fit_h - hinge).max(axis=(0, 2)) / np.maximum(np.abs(hinge).max(axis=(0, 2)), 1e-300)
    out = []
    for c, name in enumerate(tab.controls):
        col = tab.control_columns.start + c
        out.append({"name": name, "gaf_max_rel_error": float(e[:n_h, col].max()),
                    "load_max_rel_error": float(e[n_h : n_h + n_l, col].max()) if n_l else None,
                    "hinge_max_rel_error": float(row_err[c])})
    return out
