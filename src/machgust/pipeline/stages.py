"""The stages a scenario goes through, one typed call each: aerodynamics, GAFs, PSD, fit, time model and
time-domain runs.

Every function takes a :class:`~machgust.scenario.loader.Scenario` (and what an earlier stage returned,
where it can reuse it) and returns a frozen dataclass. Nothing here parses options, prints or writes a
file unless it is given a path.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from machgust.aero.coefficients import DEFAULT_AERO_K, AeroSetup, RigidCoefficients
from machgust.aero.gaf import GAF, RigidModes
from machgust.errors import InputError
from machgust.response.psd import PsdAnalysis, analyse_psd
from machgust.scenario.loader import Scenario
from machgust.scenario.loader import load_scenario as _load_scenario
from machgust.structure.modes import ModalModel
from machgust.timedomain.model import FIT_METHODS, TimeModel, build_time_model, fit_summary
from machgust.timedomain.simulation import (
    Simulation,
    simulate_discrete_gusts,
    simulate_gust_history,
    simulate_turbulence_record,
)
from machgust.timedomain.statespace import DEFAULT_LAGS

Progress = Callable[[int], None]


def load_scenario(path: str | PathLike[str]) -> Scenario:
    """Return the validated scenario of the TOML file at ``path`` (SI units and radians inside).

    Raises
    ------
    InputError
        On a missing file or a bad key, with a one-line message that names the key.

    Examples
    --------
    >>> import machgust as mg
    >>> sc = mg.load_scenario("scenarios/seed_wing_tail_m25.toml")
    >>> sc.flight.mach, round(sc.flight.altitude_m)
    (2.5, 19812)
    """
    return _load_scenario(path)


@dataclass(frozen=True)
class AeroCoefficients:
    """Rigid-body steady and unsteady coefficients of a configuration (``machgust aero``).

    Attributes
    ----------
    setup : the box grid(s) and solver settings. ``coefficients``: CL, CM per unit pitch, plunge and gust
        at each reduced frequency, steady CL_α [1/rad], CM_α [1/rad] and the centre of pressure [m].
    reference : S_ref [m²], c_ref [m], x_ref [m] of the scenario.
    """

    scenario: Scenario
    setup: AeroSetup
    coefficients: RigidCoefficients

    @property
    def cl_alpha(self) -> float:
        """Steady lift-curve slope CL_α [1/rad] on S_ref."""
        return float(self.coefficients.cl_alpha)

    @property
    def cm_alpha(self) -> float:
        """Steady pitching-moment slope CM_α [1/rad] about x_ref on S_ref·c_ref."""
        return float(self.coefficients.cm_alpha)

    def summary(self) -> dict[str, Any]:
        """Return the ``aero`` command's JSON-able result (keys in docs/cli.md)."""
        sc, setup, res = self.scenario, self.setup, self.coefficients
        ref = sc.reference
        return {
            "mach": sc.flight.mach,
            "beta": sc.flight.beta,
            "reference": {"area_m2": ref.area_m2, "chord_m": ref.chord_m, "x_m": ref.x_m},
            "boxes": {**setup.box_counts(), "box_chord_m": setup.grid.dx, "box_span_m": setup.grid.dy,
                      "grid": [setup.grid.n_rows, setup.grid.n_cols]},
            "interference": setup.interference,
            "convergence": "richardson" if setup.coarse else "none",
            "extrapolation": None if res.gate is None else res.gate.summary(),
            "steady": {"CL_alpha": res.cl_alpha, "CM_alpha": res.cm_alpha, "x_cp_m": res.x_cp_m,
                       **self._control_keys(0, lambda z: float(np.real(z)))},
            "surfaces": [{"name": n, "CL_alpha": v} for n, v in res.surface_cl_alpha.items()],
            "unsteady": [
                {"k": float(k),
                 "CL_pitch": _pair(res.cl[i, 0]), "CM_pitch": _pair(res.cm[i, 0]),
                 "CL_plunge": _pair(res.cl[i, 1]), "CM_plunge": _pair(res.cm[i, 1]),
                 "CL_gust": _pair(res.cl[i, 2]), "CM_gust": _pair(res.cm[i, 2]),
                 **self._control_keys(i + 1, _pair)}
                for i, k in enumerate(res.k)
            ],
        }

    def _control_keys(self, row: int, pair: Callable[[complex], Any]) -> dict[str, Any]:
        """``CL_<name>``, ``CM_<name>`` [1/rad] and ``CH_<name>`` of each control at ``row`` (0 is k = 0)."""
        res = self.coefficients
        out: dict[str, Any] = {}
        if not res.controls:
            return out
        assert res.cl_delta is not None and res.cm_delta is not None and res.ch is not None
        for c, name in enumerate(res.controls):
            out.update({f"CL_{name}": pair(res.cl_delta[row, c]), f"CM_{name}": pair(res.cm_delta[row, c]),
                        f"CH_{name}": pair(res.ch[row, c, 3 + c])})
        return out


def _pair(z: complex) -> list[float]:
    return [float(np.real(z)), float(np.imag(z))]


def aero_k(scenario: Scenario, k: Sequence[float] | None = None) -> tuple[float, ...]:
    """Return the reduced frequencies :func:`aero_coefficients` solves at: ``k``, else
    ``[aero].reduced_frequencies``, else 0, 0.05, 0.1, 0.2, 0.3, 0.5."""
    return tuple(k) if k else tuple(scenario.aero.reduced_frequencies or DEFAULT_AERO_K)


def aero_coefficients(scenario: Scenario, k: Sequence[float] | None = None, *, interference: bool | None = None,
                      progress: Progress | None = None) -> AeroCoefficients:
    """Return the Mach-box rigid-body coefficients of ``scenario`` (seed eqs. (1)–(11)).

    Parameters
    ----------
    k : reduced frequencies ω·c_ref/(2U) (default: ``[aero].reduced_frequencies`` or 0, 0.05, …).
    interference : False solves each component alone (no upstream → downstream downwash); None keeps
        the scenario's setting.
    progress : called with 1 after each solve (progress bars).

    Examples
    --------
    >>> import machgust as mg
    >>> a = mg.aero_coefficients(mg.load_scenario("scenarios/seed_wing_tail_m25.toml"), k=(0.0,))
    >>> print(f"{a.cl_alpha:.2f} per rad")   # on S_ref; a 2-D plate at M 2.5 has 4/beta = 1.75
    1.77 per rad
    """
    from machgust.aero.coefficients import aero_from_scenario, rigid_coefficients

    ks = aero_k(scenario, k)
    setup = aero_from_scenario(scenario, interference=interference)
    ref = scenario.reference
    res = rigid_coefficients(setup, ks, ref.area_m2, ref.x_m, ref.chord_m, progress=progress,
                             controls=scenario.controls)
    return AeroCoefficients(scenario, setup, res)


def modal_model_of(scenario: Scenario) -> ModalModel | RigidModes:
    """Return the scenario's modal model: its ``[structure]``'s free-free modes, else rigid plunge and pitch."""
    if scenario.structure is None:
        return RigidModes(scenario.reference.x_m, scenario.reference.b_ref_m)
    from machgust.structure.modes import scenario_modal_model

    return scenario_modal_model(scenario)


@dataclass(frozen=True)
class GafTable:
    """Generalized aerodynamic forces Q_ij(k), Q_ig(k) on the scenario's modes (``machgust gaf``).

    Attributes
    ----------
    gaf : the table (``gaf.k`` (n_k,), ``gaf.q_modes`` complex (n_k, n_h, n_h) [N·m per unit modal
        coordinate], ``gaf.q_gust`` complex (n_k, n_h) [N per unit W_g/U]).
    model : the modes. ``interference``: whether components were solved together.
    phase_deg : the gust reference phase Ωa [deg].
    """

    gaf: GAF
    model: ModalModel | RigidModes
    interference: bool
    phase_deg: float

    def summary(self) -> dict[str, Any]:
        """Return the ``gaf`` command's JSON-able result (keys in docs/cli.md)."""
        g, model = self.gaf, self.model
        freq = np.asarray(getattr(model, "freq_hz", np.zeros(2)), float)
        gen_mass = getattr(model, "gen_mass", None)
        return {
            "k": g.k, "b_ref_m": g.b_ref_m, "q_pa": g.q_pa, "velocity_mps": g.velocity_mps,
            "phase_deg": self.phase_deg, "interference": self.interference,
            "modes": [{"name": n, "freq_hz": float(freq[i]) if i < freq.size else 0.0,
                       "gen_mass": None if gen_mass is None else float(gen_mass[i])}
                      for i, n in enumerate(g.names)],
            "Q_modes": g.q_modes, "Q_gust": g.q_gust,
            "controls": list(g.controls), "Q_controls": g.q_controls, "hinge_modes": g.hinge_modes,
            "hinge_controls": g.hinge_controls, "hinge_gust": g.hinge_gust,
        }


def gafs(scenario: Scenario, k: Sequence[float] | None = None, *, interference: bool | None = None,
         phase_deg: float = 0.0, progress: Progress | None = None) -> GafTable:
    """Return the generalized aerodynamic and gust forces on the scenario's modes (seed eqs. (12)–(15)).

    ``k`` defaults to ``[aero].reduced_frequencies`` or a grid up to past the highest mode;
    ``phase_deg`` is the gust reference phase Ωa [deg].

    Examples
    --------
    >>> import machgust as mg
    >>> t = mg.gafs(mg.load_scenario("scenarios/seed_wing_tail_m25.toml"), k=(0.05, 0.1))
    >>> t.gaf.q_modes.shape[0], t.gaf.q_gust.shape[0]
    (2, 2)
    """
    from machgust.aero.coefficients import aero_from_scenario
    from machgust.aero.gaf import default_k, generalized_forces

    if not math.isfinite(phase_deg):
        raise InputError(f"--phase-deg: {phase_deg} is not a finite angle")
    model = modal_model_of(scenario)
    fl = scenario.flight
    freq = np.asarray(getattr(model, "freq_hz", np.zeros(2)), float)
    ks = [float(v) for v in (k or scenario.aero.reduced_frequencies
                             or default_k(float(freq.max()), scenario.reference.b_ref_m, fl.velocity_mps,
                                          max_frequency_hz=scenario.aero.max_frequency_hz))]
    setup = aero_from_scenario(scenario, interference=interference)
    g = generalized_forces(setup, model, ks, q_pa=fl.dynamic_pressure_pa, velocity_mps=fl.velocity_mps,
                           phase_rad=math.radians(phase_deg), controls=scenario.controls, progress=progress)
    return GafTable(g, model, setup.interference, float(phase_deg))


def psd(scenario: Scenario, *, interference: bool | None = None, spectrum: str | None = None,
        n_freq: int | None = None, pilot_x_m: float | None = None) -> PsdAnalysis:
    """Return the PSD gust response of a scenario with a ``[structure]`` (seed eqs. (16)–(23)).

    The p-k roots, frequency responses and, under the scenario's turbulence spectrum, every output's rms,
    Ā, N0 and the correlation of the loads at each station.

    Parameters
    ----------
    interference : False solves each component alone; None keeps the scenario's setting.
    spectrum : ``"von_karman"`` or ``"dryden"`` instead of ``[turbulence].spectrum``.
    n_freq : frequency points of the geometric grid. ``pilot_x_m``: pilot station x [m] on the centreline.

    Raises
    ------
    ModelError
        If an aeroelastic root is unstable (naming the mode and its frequency).

    Examples
    --------
    >>> import machgust as mg
    >>> a = mg.psd(mg.load_scenario("scenarios/seed_wing_tail_m25.toml"))
    >>> a.rms("pivot_bending_Nm") > 0   # per unit sigma_w [N·m]
    True
    """
    from machgust.response.frequency import DEFAULT_N_FREQ

    return analyse_psd(scenario, interference=interference, spectrum=spectrum,
                       n_freq=DEFAULT_N_FREQ if n_freq is None else n_freq, pilot_x_m=pilot_x_m)


def time_model(scenario: Scenario, *, dt_s: float | None = None, method: str = "roger",
               n_lags: int | None = None, n_zones: int | None = None, zone_split: str = "entering",
               gust_fit: str = "taps") -> TimeModel:
    """Return the scenario's time model: GAF table → rational fit → state space → exact discretisation.

    Parameters
    ----------
    dt_s : time step [s]; None chooses it from the model's band and the turbulence filter.
    method : ``"roger"``, ``"roger-minimax"`` or ``"minimum-state"``. ``n_lags``: lag roots (Roger) or
        aerodynamic states (minimum-state); None the default.
    n_zones : chordwise gust zones (default from the highest reduced frequency); ``zone_split``:
        ``"entering"`` or ``"receiving"``.
    gust_fit : ``"taps"`` (every row's gust part on a tap line through a low-pass) or ``"zones"`` (the zones
        fitted with the modes); :data:`machgust.timedomain.statespace.GUST_FITS`.

    Examples
    --------
    >>> import machgust as mg
    >>> tm = mg.time_model(mg.load_scenario("scenarios/seed_wing_tail_m25.toml"))
    >>> tm.continuous.is_stable(), tm.dt_s > 0
    (True, True)
    """
    if method not in FIT_METHODS:
        raise InputError(f"--method: {method!r} is not one of {', '.join(FIT_METHODS)}")
    return build_time_model(scenario, dt_s=dt_s, method=method, n_lags=DEFAULT_LAGS if n_lags is None else n_lags,
                            n_zones=n_zones, zone_split=zone_split, gust_fit=gust_fit)


@dataclass(frozen=True)
class FitReport:
    """The rational fit of a time model and its errors (``machgust fit``); ``summary`` its JSON form."""

    model: TimeModel
    summary: dict[str, Any]

    @property
    def max_rel_error(self) -> float:
        """The fit's largest error relative to each element's largest magnitude."""
        return float(self.summary["max_rel_error"])


def fit(scenario: Scenario, *, method: str = "roger", n_lags: int | None = None, n_zones: int | None = None,
        zone_split: str = "entering", gust_fit: str = "taps", compare: bool = False,
        model: TimeModel | None = None) -> FitReport:
    """Return the rational fit of the scenario's GAFs with its errors, poles and stability.

    ``compare`` also fits Roger with 4 lags and the smallest minimum-state fit reaching its error;
    ``model``: the scenario's time model if already built (the other options are then its own).

    Examples
    --------
    >>> import machgust as mg
    >>> r = mg.fit(mg.load_scenario("scenarios/seed_wing_tail_m25.toml"))
    >>> r.summary["stable"], r.max_rel_error < 0.05
    (True, True)
    """
    tm = model or time_model(scenario, dt_s=0.005, method=method, n_lags=n_lags, n_zones=n_zones,
                             zone_split=zone_split, gust_fit=gust_fit)
    return FitReport(tm, fit_summary(tm, compare=compare))


def simulate(scenario: Scenario, *, duration_s: float = 300.0, seed: int = 0, dt_s: float | None = None,
             turbulence_model: str = "fitted", model: TimeModel | None = None,
             frequency_domain: PsdAnalysis | None = None, log_path: str | PathLike[str] | None = None,
             csv_path: str | PathLike[str] | None = None) -> Simulation:
    """Return a turbulence record of the scenario's time model, its rms checked against the PSD method.

    Each output's record rms is compared with the frequency-domain rms of the Mach-box GAFs (no rational
    fit) within its 95 % interval for the record's length, and with the fitted model's own stationary rms.

    Parameters
    ----------
    duration_s : record length [s]. ``seed``: the ``numpy.random.Generator`` seed (same seed, same bits).
    dt_s : time step [s] (None: from the band). ``turbulence_model``: ``"fitted"``, ``"mil"`` or
        ``"synthesis"``. ``model``: the scenario's time model if already built (at that step).
    frequency_domain : the scenario's :func:`psd` if already computed.
    log_path : write the MCAP run log there (a new file). ``csv_path``: write the record as CSV (a new file).

    Examples
    --------
    >>> import machgust as mg
    >>> sc = mg.load_scenario("scenarios/seed_wing_tail_m25.toml")
    >>> run = mg.simulate(sc, duration_s=120.0, seed=1)
    >>> run.check("pivot_bending_Nm").within
    True
    """
    t0 = time.perf_counter()
    tm = model or time_model(scenario, dt_s=dt_s)
    run = simulate_turbulence_record(tm, scenario, duration_s=duration_s, seed=seed,
                                     turbulence_model=turbulence_model, frequency_domain=frequency_domain)
    rms_p = {nm: o["rms_psd"] for nm, o in run.summary["outputs"].items()}
    return _finish(scenario, run, log_path, csv_path, t0, seed, extra={"rms_psd": rms_p})


def discrete_gusts(scenario: Scenario, gradients_m: Sequence[float] | None = None, *, dt_s: float | None = None,
                   model: TimeModel | None = None, log_path: str | PathLike[str] | None = None,
                   csv_path: str | PathLike[str] | None = None) -> Simulation:
    """Return the responses to CS-25.341 1−cos gusts (F_g = 1) of gradient distances H [m].

    ``gradients_m`` None runs the regulation's sweep (30…350 ft). Each gust is followed by 3 s of response;
    ``summary["discrete_gusts"]`` lists each output's peak per gust.

    Examples
    --------
    >>> import machgust as mg
    >>> run = mg.discrete_gusts(mg.load_scenario("scenarios/seed_wing_tail_m25.toml"), gradients_m=(30.0,))
    >>> len(run.summary["discrete_gusts"])
    1
    """
    t0 = time.perf_counter()
    tm = model or time_model(scenario, dt_s=dt_s)
    return _finish(scenario, simulate_discrete_gusts(tm, scenario, gradients_m), log_path, csv_path, t0, 0)


def gust_history(scenario: Scenario, gust_csv: str | PathLike[str], *, dt_s: float | None = None,
                 model: TimeModel | None = None, log_path: str | PathLike[str] | None = None,
                 csv_path: str | PathLike[str] | None = None) -> Simulation:
    """Return the response to the gust history of a CSV file (columns ``t_s``, ``w_mps``; a uniform step,
    the model's step unless ``dt_s`` is given)."""
    from machgust.gust.discrete import read_gust_csv

    t0 = time.perf_counter()
    t, w = read_gust_csv(Path(gust_csv))
    step = float(t[1] - t[0]) if dt_s is None else dt_s
    reason = "the step of --gust-csv" if dt_s is None else "given (--dt-s)"
    tm = model or time_model(scenario, dt_s=step)
    return _finish(scenario, simulate_gust_history(tm, t, w, dt_reason=reason), log_path, csv_path, t0, 0)


def control_history(scenario: Scenario, control_csv: str | PathLike[str], *,
                    gust_csv: str | PathLike[str] | None = None, dt_s: float | None = None,
                    model: TimeModel | None = None, log_path: str | PathLike[str] | None = None,
                    csv_path: str | PathLike[str] | None = None) -> Simulation:
    """Return the response to control commands of a CSV file and, with ``gust_csv``, a gust history.

    ``control_csv`` has the columns ``t_s`` and ``delta_<name>_cmd_rad`` [rad] for some or all of the
    scenario's ``[[controls]]`` (the others are held at 0); ``gust_csv`` the columns ``t_s``, ``w_mps``
    on the same times (without it the gust is 0). Each command is held over its step (zero-order hold,
    as the discrete model assumes); a uniform step, the model's step unless ``dt_s`` is given.

    ``summary`` (the ``simulate --control-csv`` JSON object): ``dt_s`` [s], ``dt_reason``, ``seed``
    (None), ``model_sha256`` (the discrete model's digest), ``samples``; ``outputs``: per output
    (modal coordinates, accelerations, loads, then per control ``delta_<name>_rad``,
    ``delta_rate_<name>_rad_s``, ``hinge_moment_<name>_Nm``) its ``unit``, ``peak`` and ``rms_time``;
    ``commands``: per command input its ``unit`` and ``peak``; ``log`` (the MCAP path or None) and
    ``wall_s``.

    Raises
    ------
    InputError
        On a bad file (one line naming the file, line and problem), a column that names no command of
        the scenario, or gust and command files on different times.

    Examples
    --------
    >>> import tempfile, pathlib, machgust as mg
    >>> csv = pathlib.Path(tempfile.mkdtemp()) / "cmd.csv"
    >>> _ = csv.write_text("t_s,delta_aileron_cmd_rad\\n" + "".join(f"{0.002 * k!r},0.01\\n" for k in range(500)))
    >>> run = mg.control_history(mg.load_scenario("scenarios/sst_m27.toml"), csv)
    >>> run.kind, round(run.summary["outputs"]["delta_aileron_rad"]["peak"], 3)
    ('control-csv', 0.01)
    """
    from machgust.gust.discrete import read_gust_csv
    from machgust.records.files import read_command_csv

    t0 = time.perf_counter()
    names = tuple(f"delta_{c.name}_cmd_rad" for c in scenario.controls)
    t, given = read_command_csv(Path(control_csv), names)
    if gust_csv is None:
        w = np.zeros(t.size)
    else:
        tg, w = read_gust_csv(Path(gust_csv))
        if tg.size != t.size or np.abs(tg - t).max() > 1e-9 * max(float(t[1] - t[0]), 1e-300):
            raise InputError(f"--gust-csv: its times ({tg.size} rows, {tg[0]:g} .. {tg[-1]:g} s) differ from "
                             f"--control-csv's ({t.size} rows, {t[0]:g} .. {t[-1]:g} s); give both on the same times")
    step = float(t[1] - t[0]) if dt_s is None else dt_s
    reason = "the step of --control-csv" if dt_s is None else "given (--dt-s)"
    tm = model or time_model(scenario, dt_s=step)
    commands = np.zeros((t.size, tm.discrete.n_other))
    for name, values in given.items():
        commands[:, tm.discrete.input_names.index(name) - 1] = values
    run = simulate_gust_history(tm, t, w, dt_reason=reason, commands=commands, option="--control-csv")
    return _finish(scenario, run, log_path, csv_path, t0, 0)


def _finish(scenario: Scenario, run: Simulation, log_path: str | PathLike[str] | None,
            csv_path: str | PathLike[str] | None, t0: float, seed: int,
            extra: dict[str, Any] | None = None) -> Simulation:
    """Write the run's log and CSV where asked and complete its summary (``seed``, ``log``, ``wall_s``)."""
    from machgust.records.files import write_timeseries_csv
    from machgust.records.runlog import LOG_JSON_EVERY, write_run_log

    dm, rec = run.model.discrete, run.record
    if csv_path is not None:
        write_timeseries_csv(csv_path, rec.t, rec.w, rec.y, dm.output_names)
    log = None
    if log_path is not None:
        log = str(write_run_log(log_path, scenario_text=scenario.text, scenario_name=scenario.name, seed=seed,
                                dt_s=dm.dt_s, model=dm, record=rec, inputs=_inputs(run), kind=run.kind,
                                extra_metadata=extra or {}, scenario_source=scenario.source, x0=run.x0,
                                w_history=run.w_history, segment_starts=run.segment_starts,
                                json_every=LOG_JSON_EVERY))
    return replace(run, summary={**run.summary, "seed": seed, "log": log, "wall_s": time.perf_counter() - t0})



def _inputs(run: Simulation) -> dict[str, np.ndarray]:
    """Return the run's external inputs by name (the gust, and the commands when it had any)."""
    out = {"w_gust_mps": run.record.w}
    if run.other is not None:
        out.update({n: run.other[:, i] for i, n in enumerate(run.model.discrete.input_names[1:])})
    return out
