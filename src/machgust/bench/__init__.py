"""Benchmarks: measured figures (medians of repeated runs) against named peers, never pass/fail gates."""

from __future__ import annotations

from typing import Any

from machgust.errors import InputError, ModelError
from machgust.scenario.loader import Scenario


def bench_all(scenario: Scenario, *, repeats: int = 3, quick: bool = False) -> dict[str, Any]:
    """Return every benchmark section of ``machgust bench`` for ``scenario`` (keys in docs/cli.md).

    The Mach box and GAFs always; with a ``[structure]`` also psd, rational fit, time domain, JSBSim
    co-simulation, MCAP logging, FMU and Dask sweep. ``quick``: fewer box densities and shorter runs.
    """
    from machgust.bench.core import bench_gaf, bench_machbox
    from machgust.pipeline.stages import modal_model_of

    if repeats < 1:
        raise InputError(f"--repeats: {repeats} must be ≥ 1")
    densities = (30, 45, 60) if quick else (40, 60, 90, 130, 160)
    result: dict[str, Any] = {"machbox": bench_machbox(scenario, densities=densities, repeats=repeats,
                                                       n_k=8 if quick else 40)}
    result["gaf"] = bench_gaf(scenario, modal_model_of(scenario), n_k=8 if quick else 40, repeats=repeats)
    if scenario.structure is None:
        return result
    from machgust.bench.core import bench_cosim, bench_psd, bench_rfa, bench_timedomain
    from machgust.bench.fmu import bench_fmu
    from machgust.bench.runlog import bench_logging
    from machgust.bench.sweep import bench_sweep_psd
    from machgust.integrations.fmu.export import FmuBuildError

    result["psd"] = bench_psd(scenario, repeats=1 if quick else repeats)
    result["rfa"] = bench_rfa(scenario, repeats=1 if quick else 3)
    result["timedomain"] = bench_timedomain(scenario, hours=0.1 if quick else 1.0)
    if scenario.controls:
        from machgust.bench.core import bench_gla

        result["gla"] = bench_gla(scenario, hours=0.1 if quick else 1.0, repeats=1 if quick else repeats)
    try:
        result["cosim"] = bench_cosim(scenario, duration_s=5.0 if quick else 20.0)
    except ModelError as exc:  # e.g. JSBSim cannot trim the generated aircraft there: say so, go on
        result["cosim"] = {"problem": str(exc)}
    result["logging"] = bench_logging(scenario, duration_s=60.0 if quick else 600.0, repeats=3 if quick else 5)
    try:
        result["fmu"] = bench_fmu(scenario, quick=quick)
    except FmuBuildError as exc:  # no C compiler: say so instead of a number
        result["fmu"] = {"problem": str(exc)}
    result["sweep"] = bench_sweep_psd(scenario, repeats=1 if quick else 3)
    return result
