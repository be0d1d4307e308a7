"""MCAP run logs of JSBSim co-simulations (``machgust cosim --log``) and their replay.

A cosim log is an ordinary machgust run log (:mod:`machgust.records.runlog`, kind ``cosim``):

- model: the co-simulation block's :class:`~machgust.discrete.DiscreteModel` (elastic runs), whose
  inputs are the gust at x = 0 and the JSBSim rigid-body signals the loop fed it each step
  (``w_gust_mps``, ``theta_rad``, ``hdot_mps``, ``q_radps``, ``hddot_mps2``, ``qdot_radps2``; see
  :data:`machgust.timedomain.statespace.COSIM_INPUTS`; then the control commands ``delta_<name>_cmd_rad``
  of a scenario with ``[[controls]]``, JSBSim's elevator on the ``elevator`` control's) — all logged,
  every sample, float64 — and whose outputs
  (the block's loads and accelerations) are logged as they were computed in the loop. The block starts
  from rest (x0 = 0, empty delay line), one segment.
  A ``--rigid`` run has no block: its "model" is a zero-state placeholder with the single input
  ``w_gust_mps`` and the single output ``cg_accel_g`` (JSBSim's ΔNz), so the log has the same layout.
- extra metadata ``cosim``: what re-runs it (aircraft, duration_s, dt_s, seed, discrete_gust_h_ft,
  elastic, gust, the controller file's object of a ``--controller`` run, the pilot's elevator command
  per step of a ``--pilot-csv`` run), the result's trim and drift, the loop body (``exchange``: ``c-extension``,
  ``python-ctypes`` or ``python-numpy``), wall time, and the JSBSim version.

Replay (:func:`replay_cosim`) does two checks and reports both:

1. block: rebuild the block from the LOGGED scenario text and dt (with OpenBLAS on one thread, as
   :func:`~.cosim.cosim` builds it — its threading changes the bits), compare its digest with the logged
   one, step it from rest on the LOGGED JSBSim inputs with the arithmetic of the logged loop body and
   compare the outputs bit for bit (elastic runs only). This needs neither JSBSim nor its version.
2. rerun: run the whole co-simulation again (JSBSim + block, same scenario text, aircraft, dt, gust,
   seed) and compare every logged input and output bit for bit. JSBSim is deterministic at a fixed dt
   on one machine and build (checked: two runs in one process and in separate processes give the
   same bits), so this holds on the machine that wrote the log with the same JSBSim version; another
   JSBSim version or CPU may differ, which the result says (``jsbsim_version_logged``/``_here``).

``identical`` is True when every check run is identical.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from machgust.errors import InputError, MachgustError

KIND = "cosim"


def rigid_placeholder_model(dt_s: float):
    """Return the zero-state model standing for a ``--rigid`` run in its log (input w, output ΔNz)."""
    from machgust.timedomain.discrete import DiscreteModel

    return DiscreteModel(float(dt_s), np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1)),
                         np.zeros(1), ("w_gust_mps",), ("m/s",), ("cg_accel_g",), ("g",), ())


def jsbsim_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("jsbsim")
    except PackageNotFoundError:
        return "unknown"


def write_cosim_log(path, scenario, r, *, seed: int, discrete_gust_h_ft: float | None, duration_s: float,
                    gust: bool = True, controller=None, elevator_cmd_norm: np.ndarray | None = None) -> Path:
    """Write the run log of the co-simulation result ``r`` (:class:`machgust.integrations.jsbsim.cosim.CosimResult`);
    ``controller`` (its file's JSON object) and the pilot's ``elevator_cmd_norm`` per step are kept in
    the metadata, so that the replay rebuilds and re-runs the same loop."""
    from machgust.records.runlog import LOG_JSON_EVERY, write_run_log
    from machgust.timedomain.timeseries import Record

    elastic = r.model is not None
    model = r.model if elastic else rigid_placeholder_model(r.dt_s)
    inputs = ({nm: r.u[:, k] for k, nm in enumerate(model.input_names)} if elastic else {"w_gust_mps": r.w_mps})
    extra = {KIND: {"aircraft": r.aircraft, "duration_s": float(duration_s), "dt_s": r.dt_s, "seed": int(seed),
                    "discrete_gust_h_ft": discrete_gust_h_ft, "elastic": elastic, "gust": bool(gust),
                    "exchange": r.exchange, "steps": r.steps, "wall_s": r.wall_s,
                    "trim": {"alpha_deg": r.alpha_deg, "throttle": r.throttle, "elevator_deg": r.elevator_deg},
                    "drift": {"altitude_ft": r.drift_altitude_ft, "mach": r.drift_mach},
                    "jsbsim_version": jsbsim_version(),
                    "controller": None if controller is None else controller.to_json(),
                    "elevator_cmd_norm": None if elevator_cmd_norm is None else [float(v) for v in elevator_cmd_norm]}}
    return write_run_log(path, scenario_text=scenario.text, scenario_name=scenario.name, seed=seed, dt_s=r.dt_s,
                         model=model, record=Record(r.t, r.w_mps, r.y), inputs=inputs, kind=KIND,
                         extra_metadata=extra, scenario_source=scenario.source, json_every=LOG_JSON_EVERY)


def _bitwise(a: np.ndarray, b: np.ndarray, names, t) -> dict[str, Any]:
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        return {"identical": False, "max_abs_error": None, "first_difference": None,
                "problem": f"shapes differ: {a.shape} and {b.shape}"}
    same = a.view(np.uint64) == b.view(np.uint64)
    first = None
    if not same.all():
        k, j = np.argwhere(~same)[0]
        first = {"channel": names[j], "t_s": float(t[k])}
    return {"identical": bool(same.all()), "max_abs_error": float(np.nanmax(np.abs(a - b))) if a.size else 0.0,
            "first_difference": first, "problem": None}


def replay_cosim(path, *, rerun: bool = True) -> dict[str, Any]:
    """Return the replay of a cosim run log (see the module docstring): the block on the logged JSBSim
    inputs and, with ``rerun``, the whole co-simulation again, both compared bit for bit.

    Returns the keys of :func:`machgust.records.runlog.replay` (``identical``, ``max_abs_error``,
    ``first_difference`` and ``problem`` summarise all checks) plus ``mode``, ``block``, ``rerun``
    ({"identical", "max_abs_error", "first_difference", "problem"} or None when not run) and
    ``jsbsim_version_logged``/``jsbsim_version_here``.
    """
    from machgust.gla.controller import parse_controller
    from machgust.integrations.jsbsim.cosim import _increment_block, cosim, replay_block
    from machgust.records.runlog import read_run_log
    from machgust.scenario.loader import parse_scenario
    from machgust.timedomain._blas import single_blas_thread

    lg = read_run_log(path)
    md = lg.metadata
    if lg.kind != KIND:
        raise InputError(f"{path}: a {lg.kind!r} log, not a cosim log (machgust replay handles it)")
    opts = lg.extra[KIND]
    result: dict[str, Any] = {
        "log": str(path), "scenario": md["scenario_name"], "seed": lg.seed, "kind": lg.kind, "dt_s": lg.dt_s,
        "samples": lg.samples, "planned_samples": lg.planned, "recovered": lg.recovered,
        "model_sha256_logged": md["model_sha256"], "model_sha256_rebuilt": None, "model_identical": False,
        "max_abs_error": None, "identical": False, "first_difference": None, "problem": None,
        "mode": "block on the logged JSBSim inputs" + (" + full JSBSim re-run" if rerun else ""),
        "block": None, "rerun": None, "exchange": opts["exchange"],
        "jsbsim_version_logged": opts.get("jsbsim_version"), "jsbsim_version_here": jsbsim_version(),
    }
    in_names, out_names = json.loads(md["input_names"]), json.loads(md["output_names"])
    try:
        sc = parse_scenario(md["scenario_text"], name=md["scenario_name"],
                            source=md.get("scenario_source") or f"{path}:scenario_text")
        ctl = None if opts.get("controller") is None else parse_controller(opts["controller"], f"{path}: controller")
        pilot = None if opts.get("elevator_cmd_norm") is None else np.array(opts["elevator_cmd_norm"], float)
        with single_blas_thread():  # as cosim() builds it: OpenBLAS's threading changes the bits
            model = (_increment_block(sc, lg.dt_s, ctl).stepper.model if opts["elastic"]
                     else rigid_placeholder_model(lg.dt_s))
    except MachgustError as exc:
        result["problem"] = f"model no longer builds from the logged scenario: {exc}"
        return result
    result["model_sha256_rebuilt"] = model.digest()
    result["model_identical"] = model.digest() == md["model_sha256"]
    problems = [] if result["model_identical"] else [
        "model no longer builds identically (state-space digest differs from the logged one)"]
    if list(model.input_names) != in_names or list(model.output_names) != out_names:
        result["problem"] = "model no longer builds identically (its inputs or outputs differ from the log's)"
        return result
    logged_u = np.column_stack([lg.inputs[nm] for nm in in_names])
    logged_y = np.column_stack([lg.outputs[nm] for nm in out_names])
    checks = []
    if opts["elastic"]:
        try:
            y = replay_block(model, logged_u, opts["exchange"])
            result["block"] = _bitwise(y, logged_y, out_names, lg.t)
        except MachgustError as exc:
            result["block"] = {"identical": False, "max_abs_error": None, "first_difference": None,
                               "problem": str(exc)}
        checks.append(("block", result["block"]))
    if rerun and lg.recovered:
        problems.append("incomplete log: not re-run through JSBSim (the run's end is missing)")
    elif rerun:
        try:
            r = cosim(sc, opts["aircraft"], opts["duration_s"], opts["dt_s"], opts["seed"],
                      opts["discrete_gust_h_ft"], elastic=opts["elastic"], gust=opts["gust"],
                      exchange="auto" if opts["exchange"] == "c-extension" else "python", controller=ctl,
                      elevator_cmd_norm=pilot)
            u = r.u if r.u is not None else r.w_mps[:, None]  # rigid runs feed the block nothing
            if r.exchange != opts["exchange"]:
                problems.append(f"the re-run's loop body is {r.exchange}, the log's {opts['exchange']}")
            result["rerun"] = _bitwise(np.column_stack([u, r.y]), np.column_stack([logged_u, logged_y]),
                                       in_names + out_names, lg.t)
        except MachgustError as exc:
            result["rerun"] = {"identical": False, "max_abs_error": None, "first_difference": None,
                               "problem": f"re-run failed: {exc}"}
        checks.append(("rerun", result["rerun"]))
    if not checks:
        problems.append("nothing to compare")
    for name, c in checks:
        if c["problem"]:
            problems.append(f"{name}: {c['problem']}")
    errs = [c["max_abs_error"] for _, c in checks if c["max_abs_error"] is not None]
    result["max_abs_error"] = max(errs) if errs else None
    result["identical"] = bool(checks) and all(c["identical"] for _, c in checks) and result["model_identical"]
    firsts = [f"{name}: {c['first_difference']['channel']}" for name, c in checks if c["first_difference"]]
    result["first_difference"] = next((c["first_difference"] for _, c in checks if c["first_difference"]), None)
    if firsts:
        problems.append("differs in " + ", ".join(firsts))
    result["problem"] = "; ".join(problems) or None
    return result
