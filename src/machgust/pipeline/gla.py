"""Gust-load alleviation as pipeline calls: design a feedback law on a scenario's time model
(:func:`gla`) and run the time model with a law in the loop (:func:`simulate_controller`)."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from machgust.errors import InputError
from machgust.gla.controller import Controller, as_controller
from machgust.gla.design import GlaDesign, GlaOptions, Plants
from machgust.scenario.loader import Scenario
from machgust.timedomain.model import TimeModel
from machgust.timedomain.simulation import Simulation

#: Points of the frequency grids: the GAF plant's (as ``machgust psd``) and the state-space model's.
N_FREQ_GAF, N_FREQ_SS = 2000, 3000

#: The longest step a law is sampled at [s]. The law's sample-and-hold adds about 1.5 steps of delay to
#: the loop: at the SST model's own 4-ms step the sampled closed loop's pilot acceleration was 2.4 % off
#: the continuous one, above the 2 % the step (1 %) and the hold together are allowed.
GLA_MAX_DT_S = 0.002


def _at_step(tm: TimeModel, dt_s: float, reason: str) -> TimeModel:
    """Return ``tm`` with its discrete model at ``dt_s`` [s] (the same continuous model) unless it is already."""
    from machgust.timedomain.statespace import discretize

    if abs(tm.dt_s - dt_s) <= 1e-12 * dt_s:
        return tm
    return replace(tm, discrete=discretize(tm.continuous, dt_s), dt_s=float(dt_s), dt_reason=reason)


def _plants(scenario: Scenario, tm: TimeModel, sigma_w_mps: float) -> Plants:
    """Return the GAF-table plant and the state-space model's responses (:class:`~machgust.gla.design.Plants`)
    with the scenario's turbulence PSD at ``sigma_w_mps`` [m/s]."""
    from machgust.gla.loop import state_space_responses
    from machgust.gust.spectra import turbulence_psd
    from machgust.response.plant import Actuators, plant_from_table
    from machgust.structure.modes import scenario_modal_model

    ss, turb = tm.continuous, tm.turbulence
    fd = plant_from_table(scenario_modal_model(scenario), ss.table, Actuators.of(scenario.controls),
                          b_ref_m=tm.b_ref_m, velocity_mps=ss.velocity_mps)
    omega_fd = np.geomspace(1e-4 * fd.omega_max, fd.omega_max, N_FREQ_GAF)
    fd_w, fd_u = fd.responses(omega_fd)
    top = 10.0 * max(max(c.actuator_omega_rad_s for c in scenario.controls), fd.omega_max)
    omega_ss = np.geomspace(omega_fd[0], top, N_FREQ_SS)
    ss_w, ss_u = state_space_responses(ss, omega_ss)

    def psd(w):
        return turbulence_psd(turb.spectrum, w, sigma_w_mps, turb.scale_m, ss.velocity_mps)

    return Plants(fd, omega_fd, fd_w, fd_u, psd(omega_fd), ss.output_names, omega_ss, ss_w, ss_u, psd(omega_ss))


@dataclass(frozen=True)
class GlaReport:
    """A designed gust-load-alleviation law (``machgust gla``): the design, the time model it was made on,
    the controller file written (``path``, or None), the seconds the model took (``model_s``), the plants'
    frequency data and the figures written (:mod:`machgust.plots.gla`)."""

    design: GlaDesign
    model: TimeModel
    objective: str
    path: Path | None
    model_s: float
    plants: Plants | None = None
    """The frequency data the law was designed and checked on (per unit σ_w)."""
    plots: tuple[Path, ...] = ()
    """The figures written (``plots_dir``), PNG and CSV."""

    @property
    def controller(self) -> Controller:
        return self.design.controller

    def rms_ratio(self, name: str) -> float:
        """Return the closed/open rms ratio of output ``name`` by the frequency-domain method from the GAFs."""
        fd = self.design.evaluation["frequency_domain"]
        return float(fd["closed_rms"][name] / fd["open_rms"][name])

    def summary(self) -> dict[str, Any]:
        """Return the ``gla`` command's JSON object (keys documented at :func:`gla`)."""
        d, ev, ctl = self.design, self.design.evaluation, self.design.controller
        fd, st = ev["frequency_domain"], ev["state_space"]
        outputs = {}
        for n, o in fd["open_rms"].items():
            c = fd["closed_rms"][n]
            outputs[n] = {"rms_open": o, "rms_closed": c, "ratio": c / o if o > 0 else None,
                          "rms_open_state_space": st["open_rms"].get(n),
                          "rms_closed_state_space": st["closed_rms"].get(n)}
        return {
            "objective": self.objective, "sensors": list(ctl.sensors), "commands": list(ctl.commands),
            "controls": [e["name"] for e in ev["limits"]],
            "controller": {"order": ctl.order, "dt_s": ctl.dt_s, "noise": d.noise, "file": None if self.path is None
                           else str(self.path)},
            "reduced_plant": {"order": d.plant_order, "error_bound": d.plant_error_bound,
                              "hankel_singular_values": d.hsv[: d.plant_order + 4].tolist()},
            "objective_ratio": self.rms_ratio(self.objective),
            "rms_source": "closed loop of the frequency-domain method from the GAF table (modal equations with "
                          "Q(k), no rational fit; its band), per unit sigma_w; *_state_space: the continuous "
                          "state-space model's closed loop to 10x the fastest actuator",
            "outputs": outputs,
            "margins": ev["margins"], "limits": ev["limits"], "closed_loop_poles": ev["closed_loop_poles"],
            "candidates": [{"noise": c.noise, "order": c.order, "objective_ratio": c.objective_ratio,
                            "failed": list(c.failed)} for c in d.candidates],
            "design_s": d.design_s, "model_s": self.model_s,
            "plots": [str(p) for p in self.plots],
        }


def gla(scenario: Scenario, *, controls: tuple[str, ...] | None = None, sensors: tuple[str, ...] | None = None,
        objective: str = "pivot_bending_Nm", out: str | PathLike[str] | None = None, model: TimeModel | None = None,
        options: GlaOptions | None = None, plots_dir: str | PathLike[str] | None = None) -> GlaReport:
    """Return a gust-load-alleviation law for the scenario's ``[[controls]]`` (:mod:`machgust.gla.design`).

    Parameters
    ----------
    controls : names of the controls the law drives (default all). ``sensors``: outputs it reads
        (default ``cg_accel_g``, ``pilot_accel_g``). ``objective``: the output whose rms it lowers.
    out : write the controller file there (JSON, :mod:`machgust.gla.controller`; a new file), for
        ``simulate --controller``.
    model : the scenario's time model if already built. The law's step is the model's, at most
        :data:`GLA_MAX_DT_S` (the model is discretised again at that step when its own is longer).
    plots_dir : write the figures there (:func:`machgust.plots.gla.write_gla_figures`: open/closed-loop
        PSDs of the objective and sensors, each command's loop with its margins; PNG and CSV).

    ``summary()`` (the ``gla --json`` object): ``objective``, ``sensors``, ``commands``, ``controls``;
    ``controller`` {``order``, ``dt_s`` [s], ``noise`` (the ν chosen), ``file``}; ``objective_ratio``
    (closed/open rms); ``outputs``: per output ``rms_open``, ``rms_closed``, ``ratio`` by the
    frequency-domain method from the GAF table and ``rms_open_state_space``, ``rms_closed_state_space``
    by the continuous state-space model (per unit σ_w; ``rms_source`` says so); ``margins``: per control
    {``gaf_plant``, ``state_space``: {``gain_db``, ``gain_hz``, ``phase_deg``, ``phase_hz``}} with the loop
    broken at its command; ``limits``: per control its deflection and rate rms per unit σ_w [rad, rad/s],
    limits and ``*_limit_use`` (3 rms at σ_w = 1 m/s over the limit); ``closed_loop_poles`` {``stable``,
    ``max_real_1_per_s``, ``oscillatory`` [{``freq_hz``, ``damping_ratio``}], ``real_1_per_s``};
    ``candidates``: every law tried (``noise``, ``order``, ``objective_ratio``, ``failed``); ``design_s``
    and ``model_s`` [s]; ``plots``: the figure files written (empty without ``plots_dir``).

    Raises
    ------
    InputError
        Without ``[[controls]]``, or on an unknown control, sensor or objective (naming the option).
    ModelError
        When no law meets the goals.

    Examples
    --------
    >>> import machgust as mg
    >>> from machgust.pipeline.gla import gla
    >>> r = gla(mg.load_scenario("scenarios/sst_m27.toml"))
    >>> r.summary()["closed_loop_poles"]["stable"], r.rms_ratio("pivot_bending_Nm") < 0.85
    (True, True)
    """
    from machgust.gla.design import design_gla
    from machgust.gust.turbulence import turbulence_filter
    from machgust.pipeline.stages import time_model

    if not scenario.controls:
        raise InputError(f"{scenario.source}: no [[controls]]; gust-load alleviation needs control surfaces")
    opts = options or GlaOptions()
    known = [c.name for c in scenario.controls]
    chosen = tuple(controls) if controls else tuple(known)
    for n in chosen:
        if n not in known:
            raise InputError(f"--control: {n!r} is not one of {', '.join(known)}")
    t0 = time.perf_counter()
    tm = model or time_model(scenario)
    if tm.dt_s > GLA_MAX_DT_S:
        tm = _at_step(tm, GLA_MAX_DT_S, f"a law is sampled at {GLA_MAX_DT_S * 1e3:g} ms or faster")
    model_s = time.perf_counter() - t0
    names = tm.continuous.output_names
    usable = [n for n in names if not n.startswith(("q_", "delta_"))]
    for n in sensors or opts.sensors:
        if n not in usable:
            raise InputError(f"--sensors: {n!r} is not one of {', '.join(usable)}")
    if objective not in usable:
        raise InputError(f"--objective: {objective!r} is not one of {', '.join(usable)}")
    opts = replace(opts, controls=chosen, sensors=tuple(sensors or opts.sensors), objective=objective)
    plants = _plants(scenario, tm, 1.0)
    filt = turbulence_filter("dryden" if tm.turbulence.spectrum == "dryden" else "von_karman", 1.0,
                             tm.turbulence.scale_m, tm.continuous.velocity_mps)
    surfaces = [c for c in scenario.controls if c.name in chosen]
    design = design_gla(tm.continuous, tm.dt_s, plants, filt, surfaces, opts)
    fd = design.evaluation["frequency_domain"]
    ctl = replace(design.controller, meta={
        "scenario": scenario.name, "plant_sha256": tm.discrete.digest(),
        "design": {"objective": objective, "controls": list(chosen), "sensors": list(opts.sensors),
                   "noise": design.noise, "plant_order": design.plant_order,
                   "objective_ratio": float(fd["closed_rms"][objective] / fd["open_rms"][objective])}})
    design = replace(design, controller=ctl)
    path = ctl.write(out) if out is not None else None
    report = GlaReport(design, tm, objective, path, model_s, plants)
    if plots_dir is not None:
        from machgust.plots.gla import write_gla_figures

        report = replace(report, plots=tuple(write_gla_figures(report, plots_dir)))
    return report


def simulate_controller(scenario: Scenario, controller: str | PathLike[str] | Controller, *, duration_s: float = 300.0,
                        seed: int = 0, turbulence_model: str = "fitted", model: TimeModel | None = None,
                        csv_path: str | PathLike[str] | None = None) -> Simulation:
    """Return a turbulence record of the time model with a law (a controller file of :func:`gla`) in the loop.

    The loop is sampled at the controller's step (its discrete form). Each output's record rms (plant
    outputs, then the commands ``delta_<name>_cmd_rad``) is checked, as :func:`~machgust.pipeline.simulate`
    does, against the closed loop's own stationary rms (``rms_psd``: the sampled loop, this filter and step,
    with its 95 % interval ``ci95``, ``within``), the continuous closed loop under the exact spectrum to the
    Nyquist frequency (``rms_psd_exact``) and the closed loop of the frequency-domain method from the GAF
    table (``rms_frequency_domain``, its band only, with ``ci95_frequency_domain`` widened by the fit's
    tolerance, ``within_frequency_domain``). ``summary`` also holds ``controller`` {``file``, ``order``,
    ``sensors``, ``commands``, ``plant_matches`` (the model is the one the law was designed on)}.
    """
    from machgust.gla.loop import close_loop, closed_loop_discrete, closed_loop_state_space
    from machgust.pipeline.stages import time_model
    from machgust.response.frequency import response_statistics
    from machgust.timedomain.simulation import simulate_turbulence_record

    t0 = time.perf_counter()
    ctl, file = as_controller(controller)
    tm = _at_step(model, ctl.dt_s, "the controller's step") if model is not None else time_model(scenario,
                                                                                                   dt_s=ctl.dt_s)
    ss_cl = closed_loop_state_space(tm.continuous, ctl)
    dm_cl = closed_loop_discrete(tm.discrete, ctl)
    turb = tm.turbulence
    plants = _plants(scenario, tm, turb.sigma_w_mps)
    fd = plants.fd
    y, u = close_loop(plants.fd_w, plants.fd_u, ctl.frequency_response(plants.omega_fd),
                      [fd.names.index(s) for s in ctl.sensors])
    stats = response_statistics(np.hstack([y, u]), plants.omega_fd, plants.phi_fd, turb.sigma_w_mps,
                                fd.names + ctl.commands, fd.units + ("rad",) * len(ctl.commands))
    closed = replace(tm, continuous=ss_cl, discrete=dm_cl)
    run = simulate_turbulence_record(closed, scenario, duration_s=duration_s, seed=seed,
                                     turbulence_model=turbulence_model, frequency_domain=_Stats(stats))
    summary = {**run.summary, "dt_reason": "the controller's step", "controller": {
        **ctl.summary(file), "plant_matches": ctl.meta.get("plant_sha256") == tm.discrete.digest()},
        "seed": seed, "log": None}
    if csv_path is not None:
        from machgust.records.files import write_timeseries_csv

        write_timeseries_csv(csv_path, run.record.t, run.record.w, run.record.y, dm_cl.output_names)
    summary["wall_s"] = time.perf_counter() - t0
    return replace(run, kind="turbulence", summary=summary)


@dataclass(frozen=True)
class _Stats:
    """The closed-loop frequency-domain statistics where the turbulence run's check expects a PSD analysis."""

    stats: Any
