"""Benchmarks (``machgust bench``): measured figures, never pass/fail gates.

Each section returns a dict of measured numbers: medians of repeated runs, and ratios against the
named peer measured in the same run.
"""

from __future__ import annotations

import functools
import math
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from machgust.aero.coefficients import build_aero, rigid_upwash
from machgust.aero.geometry import build_grid
from machgust.aero.machbox import clear_coefficient_cache, influence_coefficients, solve


def median_seconds(fn: Callable[[], Any], repeats: int) -> float:
    """Return the median wall time [s] of ``repeats`` calls of ``fn`` (after one warm-up call), each
    from cold: the influence coefficients kept from an earlier call are forgotten before it."""
    fn()
    times = []
    for _ in range(repeats):
        clear_coefficient_cache()
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _per_k_solver(grid, k_values, b_ref, n_up, method="dct"):
    xc, yc = grid.centres()
    n_span = min(2 * grid.n_cols, grid.n_rows)

    def run() -> None:
        for k in k_values:
            wu = k / b_ref
            w = rigid_upwash(0.0, 2.0 * b_ref)(xc, yc, wu)
            w = np.concatenate([w] * math.ceil(n_up / 3), axis=-1)[..., :n_up]
            coeffs = influence_coefficients(grid.n_rows, n_span, wu * grid.dx / grid.beta**2, grid.mach)
            solve(grid, w, k, b_ref, coefficients=coeffs, method=method)

    return run


def bench_machbox(
    scenario, densities: tuple[int, ...] = (40, 60, 90, 130, 160), repeats: int = 3, n_k: int = 40
) -> dict[str, Any]:
    """Return Mach-box timings for ``scenario``'s planform at several box densities.

    Per density: box counts, seconds per reduced frequency (coefficients + marching solve of the
    three rigid columns pitch/plunge/gust, median of ``repeats``), and for the two smallest
    densities the same with the direct-summation solver (the peer) and the ratio. Then the fitted
    cost exponent (time per k ∝ boxes^p) and the full ``n_k``-frequency aero stage at the density
    nearest to 10,000 boxes.
    """
    surfaces, mach = scenario.surfaces, scenario.flight.mach
    b_ref = scenario.reference.b_ref_m
    ks = np.linspace(0.02, 0.6, 4)
    rows: list[dict[str, Any]] = []
    for n in densities:
        setup = build_aero(surfaces, mach, b_ref, chordwise_boxes=n, convergence="none")
        counts = setup.box_counts()
        boxes = counts["wing"] + counts["diaphragm"] + counts["wake"]
        t = median_seconds(_per_k_solver(setup.grid, ks, b_ref, 3), repeats) / len(ks)
        row = {"chordwise_boxes": n, "grid": [setup.grid.n_rows, setup.grid.n_cols], "boxes": boxes, **counts,
               "s_per_k": t}
        if n <= sorted(densities)[1]:
            t_direct = median_seconds(_per_k_solver(setup.grid, ks[:2], b_ref, 3, "direct"), 1) / 2
            row["s_per_k_direct"] = t_direct
            row["speedup_vs_direct"] = t_direct / t
        rows.append(row)
    n_boxes = np.array([r["boxes"] for r in rows], float)
    times = np.array([r["s_per_k"] for r in rows])
    exponent = float(np.polyfit(np.log(n_boxes), np.log(times), 1)[0])
    target = min(rows, key=lambda r: abs(r["boxes"] - 10_000))
    grid = build_grid(surfaces, mach, chordwise_boxes=target["chordwise_boxes"])
    k40 = np.linspace(0.0, 1.0, n_k)
    t40 = median_seconds(_per_k_solver(grid, k40, b_ref, 3), 1)
    return {
        "scenario": scenario.name,
        "mach": mach,
        "densities": rows,
        "cost_exponent": exponent,
        "goal_run": {"boxes": target["boxes"], "n_k": n_k, "seconds": t40, "goal_seconds": 10.0},
    }


def bench_psd(scenario, repeats: int = 3) -> dict[str, Any]:
    """Return the wall time [s] of the whole PSD analysis of ``scenario`` as it stands (its own box
    count and convergence setting), with and without interference, medians of ``repeats`` runs."""
    from machgust.response.psd import analyse_psd

    out: dict[str, Any] = {"chordwise_boxes": scenario.aero.chordwise_boxes, "goal_s": 3.0}
    for key, interference in (("coupled_s", None), ("no_interference_s", False)):
        out[key] = median_seconds(functools.partial(analyse_psd, scenario, interference=interference), repeats)
    return out


def bench_gaf(scenario, model, n_k: int = 40, repeats: int = 1) -> dict[str, Any]:
    """Return the time of the GAFs (all modes + gust, ``n_k`` reduced frequencies) against the
    Mach-box solves alone for the same columns (the peer): the GAF overhead is their ratio − 1."""
    from machgust.aero.coefficients import aero_from_scenario
    from machgust.aero.gaf import generalized_forces

    setup = aero_from_scenario(scenario)
    ks = np.linspace(0.0, 1.0, n_k)
    fl = scenario.flight
    n_up = model.n_modes + 1

    def full() -> None:
        generalized_forces(setup, model, ks, q_pa=fl.dynamic_pressure_pa, velocity_mps=fl.velocity_mps)

    grids = [setup.grid, *setup.coarse]

    def solves_only() -> None:
        for grid in grids:
            _per_k_solver(grid, ks, setup.b_ref_m, n_up)()

    t_full = median_seconds(full, repeats)
    t_mb = median_seconds(solves_only, repeats)
    return {"modes": model.n_modes, "n_k": n_k, "boxes": sum(setup.box_counts().values()),
            "gaf_s": t_full, "machbox_s": t_mb, "overhead": t_full / t_mb - 1.0, "goal_overhead": 0.2}


def batch_and_peer_seconds(dm, w: np.ndarray, repeats: int, n_peer: int = 100_000) -> dict[str, Any]:
    """Return the seconds of the batch simulation of ``dm`` on the gust record ``w`` (n,) from rest (the
    path of turbulence runs, :func:`~machgust.timedomain.gust_batch.simulate_gust_record`, median of
    ``repeats``: ``batch_s``; its per-model set-up, the eigendecomposition and the impulse responses,
    once: ``batch_setup_s``; ``batch_path``), of the modal recursion on the model's inputs
    (``batch_modal_s``), and of ``control.forced_response`` on the same discrete system and inputs
    (``forced_response_s``, timed on ``n_peer`` steps and scaled to n; the zone inputs are built
    outside every timing)."""
    import control

    from machgust.timedomain.discrete import modal_form, simulate_modal
    from machgust.timedomain.gust_batch import MIN_RECORD_IMPULSES, gust_plan, simulate_gust_record

    n = w.size
    u = dm.with_other(dm.zone_inputs(w))  # the zone taps, then any other inputs held at 0
    t0 = time.perf_counter()
    form, plan = modal_form(dm), gust_plan(dm)  # once per model, as in a run
    t_setup = time.perf_counter() - t0
    t_batch = median_seconds(lambda: simulate_gust_record(dm, w, np.zeros(dm.n_states)), repeats)
    t_modal = median_seconds(lambda: simulate_modal(dm, u, np.zeros(dm.n_states)), repeats)
    sys = control.ss(dm.a, dm.b, dm.c, dm.d, dm.dt_s)
    m = min(n_peer, n)
    t_peer = median_seconds(lambda: control.forced_response(sys, U=u[:m].T), 1) * n / m
    path = ("fft+modal" if plan is not None and n >= MIN_RECORD_IMPULSES * plan.lags
            else "modal" if form is not None else "dense")
    return {"batch_s": t_batch, "batch_setup_s": t_setup, "batch_path": path, "batch_modal_s": t_modal,
            "forced_response_s": t_peer, "speedup_vs_forced_response": t_peer / t_batch}


def bench_gla(scenario, hours: float = 1.0, repeats: int = 3, report=None) -> dict[str, Any]:
    """Return the gust-load-alleviation timings on a scenario with ``[[controls]]``: the design of
    ``machgust gla`` (its own ``design_s``, goal 5 s) and the closed loop's batch simulation of ``hours``
    of turbulence at the law's step against ``control.forced_response`` on the same sampled loop (goal ≥ 20×).
    ``report``: the scenario's :class:`~machgust.pipeline.gla.GlaReport` if already designed."""
    from machgust.gla.loop import closed_loop_discrete
    from machgust.pipeline.gla import gla

    report = report or gla(scenario)
    ctl = report.controller
    dm = closed_loop_discrete(report.model.discrete, ctl)
    n = int(hours * 3600 / ctl.dt_s)
    times = batch_and_peer_seconds(dm, np.random.default_rng(0).standard_normal(n), repeats)
    return {"design_s": report.design.design_s, "goal_design_s": 5.0, "controller_order": ctl.order,
            "states": dm.n_states, "dt_s": ctl.dt_s, "steps": n, **times, "goal_speedup": 20.0}


def bench_timedomain(scenario, dt_s: float = 0.005, hours: float = 1.0, repeats: int = 3) -> dict[str, Any]:
    """Return time-domain speeds: batch simulation of ``hours`` at 1/dt (the SST model; the path of
    turbulence runs and the modal recursion, see :func:`batch_and_peer_seconds`, and the dense
    recursion), the same discrete model through ``control.forced_response`` (the peer, on 100,000 steps,
    scaled), the turbulence generation for the same record, and the cost of one ``Stepper.step``."""

    from machgust.gust.turbulence import generate_turbulence, turbulence_filter
    from machgust.timedomain.discrete import Stepper, modal_form, simulate_lti
    from machgust.timedomain.model import build_time_model

    tm = build_time_model(scenario, dt_s=dt_s)
    dm = tm.discrete
    n = int(hours * 3600 / dt_s)
    rng = np.random.default_rng(0)
    w = rng.standard_normal(n)
    times = batch_and_peer_seconds(dm, w, repeats)
    zones = dm.with_other(dm.zone_inputs(w))  # every input: the zone taps, then any commands held at 0
    t_dense = median_seconds(lambda: simulate_lti(dm.a, dm.b, dm.c, dm.d, zones, np.zeros(dm.n_states)), repeats)
    filt = turbulence_filter("von_karman", 1.0, 762.0, scenario.flight.velocity_mps)
    t_turb = median_seconds(lambda: generate_turbulence(filt, dt_s, n, np.random.default_rng(1)), repeats)
    stepper = Stepper(dm)
    n_step = 20_000

    rest = [0.0] * (len(dm.input_names) - 1)  # the commands (if any) held at 0

    def steps() -> None:
        for wi in w[:n_step]:
            stepper.step([wi, *rest])

    t_step = median_seconds(steps, 1) / n_step
    from machgust.timedomain._native import compiled_stepper

    fast = compiled_stepper(dm)
    t_cstep = None
    if fast is not None:
        def csteps() -> None:
            for wi in w[:n_step]:
                fast.step([wi, *rest])

        t_cstep = median_seconds(csteps, 1) / n_step
    form = modal_form(dm)
    return {"states": dm.n_states, "zones": dm.n_zones, "dt_s": dt_s, "steps": n, **times, "batch_dense_s": t_dense,
            "modal_condition": None if form is None else form.condition,
            "turbulence_s": t_turb, "step_us": 1e6 * t_step,
            "compiled_step_us": None if t_cstep is None else 1e6 * t_cstep}


def bench_rfa(scenario, repeats: int = 3) -> dict[str, Any]:
    """Return the rational-fit timings on the scenario's time-model table (generalized-force rows:
    modes + gust zones, 40 k): Roger with 6 and with 4 optimised lags (median of ``repeats``), and
    the search for the smallest minimum-state fit reaching the 4-lag Roger error (``fit --compare``)."""
    from machgust.timedomain import rfa
    from machgust.timedomain.model import build_time_model, compare_fits

    table = build_time_model(scenario).continuous.table
    n_h = table.n_modes
    q = table.q[:, :n_h, : n_h + table.n_zones]
    q = q / np.abs(q).max()
    zone = np.r_[np.zeros(n_h, bool), np.ones(q.shape[2] - n_h, bool)]
    w = rfa.Weights(per_element=rfa.relative_element_weights(q))
    out: dict[str, Any] = {"modes": n_h, "zones": int(zone.sum()), "n_k": int(table.k.size)}
    for lags in (6, 4):
        out[f"roger_{lags}_lags_s"] = median_seconds(
            functools.partial(rfa.fit_roger, q, table.k, n_lags=lags, optimize_lags=True, weights=w, no_a2=zone,
                              no_a1=zone), repeats)
    cmp = compare_fits(table, roger_lags=4)
    out["minimum_state_search_s"] = cmp["minimum_state"]["search_s"]
    out["minimum_state_states"] = cmp["minimum_state"]["states"]
    out["roger_4_lags_states"] = cmp["roger"]["states"]
    out["goal_roger_s"], out["goal_minimum_state_s"] = 2.0, 10.0
    return out


def bench_cosim(scenario, dt_s: float = 1.0 / 200.0, duration_s: float = 20.0,
                aircraft: str = "generated") -> dict[str, Any]:
    """Return coupled JSBSim + machgust steps/s against JSBSim alone (the peer), same aircraft and dt."""
    from machgust.integrations.jsbsim.cosim import cosim, plain_jsbsim_steps_per_s

    r = cosim(scenario, aircraft, duration_s=duration_s, dt_s=dt_s, seed=1, elastic=True)
    coupled = r.steps / r.wall_s
    alone = plain_jsbsim_steps_per_s(scenario, aircraft, dt_s)
    return {"aircraft": aircraft, "dt_s": dt_s, "coupled_steps_per_s": coupled, "jsbsim_alone_steps_per_s": alone,
            "ratio": coupled / alone, "goal_ratio": 0.5}
