"""The main job (``machgust run``): a scenario end to end, with its report, plots and MCAP log in a new folder."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

from machgust.pipeline.stages import aero_coefficients, psd, simulate, time_model
from machgust.records.files import atomic_write_text, jsonable, new_run_dir
from machgust.response.psd import PsdAnalysis
from machgust.scenario.loader import Scenario
from machgust.timedomain.model import FIT_RMS_TOLERANCE

RUN_STAGES = ("aero", "psd", "psd without interference", "grid check", "figures", "time simulation")

GRID_CHECK_METHOD = ("the scenario's box count against a grid of 1/1.5 as many boxes (two grids: the error "
                     "estimate is the change between them; `machgust converge` compares with finer grids)")


@dataclass(frozen=True)
class RunResult:
    """What the main job wrote: the run's folder, its report and log; ``summary`` the ``run`` command's result."""

    out_dir: Path
    report_md: Path
    report_json: Path
    mcap_log: Path
    summary: dict[str, Any]


def run(scenario: Scenario, logs_dir: str | PathLike[str] = "logs", *, duration_s: float = 300.0, seed: int = 0,
        progress: Callable[[str], None] | None = None) -> RunResult:
    """Run the scenario end to end and write everything into a new folder under ``logs_dir``.

    Stages (:data:`RUN_STAGES`): rigid coefficients; the PSD response with and without interference
    between upstream and downstream surfaces; the grid check; the gust-force figures; the state-space
    fit with its plots; a turbulence record of ``duration_s`` [s] (seed ``seed``) with its rms checked
    against the frequency domain, logged to MCAP. ``progress`` is called with each stage's name when it is done.

    Examples
    --------
    >>> import tempfile, machgust as mg
    >>> r = mg.run(mg.load_scenario("scenarios/seed_wing_tail_m25.toml"), tempfile.mkdtemp(), duration_s=20.0)
    >>> r.report_md.is_file(), r.mcap_log.is_file()
    (True, True)
    """
    from machgust.plots.figures import gust_figures
    from machgust.plots.psd import write_psd_figures, write_record_psd_figures
    from machgust.plots.rfa import write_fit_figures, write_gust_figures
    from machgust.report import classify_files

    sc = scenario
    out = new_run_dir(Path(logs_dir), sc.name)
    tick = progress or (lambda _stage: None)
    stages: dict[str, Any] = {}
    aero = aero_coefficients(sc)
    stages["aero"] = aero.summary()
    tick("aero")
    coupled = psd(sc)
    stages["psd"] = coupled.summary()
    tick("psd")
    alone = psd(sc, interference=False)
    stages["psd_uncoupled"] = alone.summary()
    tick("psd without interference")
    stages["grid_check"] = grid_check(sc, stages["aero"], coupled, alone)
    tick("grid check")
    fig_dir = out / "figures"
    fig_dir.mkdir()
    files = [str(p) for p in write_gust_figures(gust_figures(sc), fig_dir)]
    files += [str(p) for p in write_psd_figures(coupled.stats, coupled.correlation_pairs, fig_dir,
                                                others=[("no interference", alone.stats)])]
    tick("figures")
    tm = time_model(sc)
    files += [str(p) for p in write_fit_figures(tm.continuous, tm.b_ref_m, fig_dir)]
    sim = simulate(sc, duration_s=duration_s, seed=seed, model=tm, frequency_domain=coupled,
                   log_path=out / "run.mcap", csv_path=out / "timeseries.csv")
    stages["simulate"] = sim.summary
    files += [str(p) for p in write_record_psd_figures(coupled.stats, sim.record.y, list(sim.names),
                                                       sim.summary["dt_s"], fig_dir)]
    tick("time simulation")
    written = classify_files([str(out / "report.md"), str(out / "report.json"), stages["simulate"]["log"],
                              str(out / "timeseries.csv"), *files])
    report = {"scenario": sc.name, "source": sc.source, "stages": stages, "figures": written["plots"],
              "files": written, "not_yet_in_pipeline": []}
    report_json = atomic_write_text(out / "report.json", json.dumps(jsonable(report), indent=1, allow_nan=False))
    report_md = atomic_write_text(out / "report.md", run_report_md(sc, stages, written, out))
    cg = stages["psd"]["outputs"]["cg_accel_g"]["rms"]
    cg0 = stages["psd_uncoupled"]["outputs"]["cg_accel_g"]["rms"]
    checks = {n: bool(o["within"] and o.get("within_frequency_domain", True))
              for n, o in stages["simulate"]["outputs"].items() if not n.startswith("q_")}
    summary = {"out": str(out), "report_json": str(report_json), "report_md": str(report_md),
               "figures": written["plots"], "files": written, "mcap_log": stages["simulate"]["log"],
               "cg_accel_rms_g": cg, "cg_accel_rms_uncoupled_g": cg0,
               "rms_check_within": checks, "grid_converged": stages["grid_check"]["converged"],
               "grid_worst": stages["grid_check"]["worst"]}
    return RunResult(out, Path(report_md), Path(report_json), Path(stages["simulate"]["log"]), summary)


def run_report_md(sc: Scenario, stages: dict[str, Any], written: dict[str, list[str]], out: Path) -> str:
    """Return the run's report.md: the PSD table, the grid check, the time-domain check, the figures and
    the list of files written (``written``, grouped by :func:`machgust.report.classify_files`)."""
    from machgust.report import cg_ratio_lines

    cg = stages["psd"]["outputs"]["cg_accel_g"]["rms"]
    cg0 = stages["psd_uncoupled"]["outputs"]["cg_accel_g"]["rms"]
    sim = stages["simulate"]
    md = [f"# machgust run: {sc.name}", "", f"Scenario: `{sc.source}`", "",
          "| output | unit | rms (coupled) | rms (no interference) | N0 [Hz] |", "|---|---|---|---|---|"]
    for name, o in stages["psd"]["outputs"].items():
        o0 = stages["psd_uncoupled"]["outputs"][name]
        n0 = "–" if o["N0_hz"] is None else f"{o['N0_hz']:.3f}"
        md.append(f"| {name} | {o['unit']} | {o['rms']:.5g} | {o0['rms']:.5g} | {n0} |")
    md += ["", *cg_ratio_lines(sc, cg / cg0), "",
           *grid_check_md(stages["grid_check"]), "",
           f"## Time simulation ({sim['samples']} samples at {sim['dt_s']} s, seed {sim['seed']})", "",
           f"Step: {sim['dt_s']} s, {sim['dt_reason']}.", "",
           "rms of the frequency-domain method (Mach-box GAFs, no rational fit), of the fitted time model "
           "(exact stationary rms for this filter and step) and of the record. *within*: the record's rms "
           "inside its 95 % interval around the frequency-domain rms widened by the fit's stated "
           f"{100 * FIT_RMS_TOLERANCE:g} %, and around the fitted model's.", "",
           "| output | rms (frequency domain) | rms (fitted model) | rms (record) | record / freq. domain | "
           "within (freq. domain) | within (fitted model) |",
           "|---|---|---|---|---|---|---|"]
    for name, o in sim["outputs"].items():
        if name.startswith("q_"):
            continue
        fd = o.get("rms_frequency_domain")
        fd_cells = (f"– | {o['rms_psd']:.5g} | {o['rms_time']:.5g} | – | –" if fd is None else
                    f"{fd:.5g} | {o['rms_psd']:.5g} | {o['rms_time']:.5g} | {o['ratio_frequency_domain']:.4f} | "
                    f"{'yes' if o['within_frequency_domain'] else 'NO'}")
        md.append(f"| {name} | {fd_cells} | {'yes' if o['within'] else 'NO'} |")
    md += ["", "## Figures", ""]
    md += [f"![{Path(f).stem}](figures/{Path(f).name})" for f in written["plots"]]
    md += ["", f"MCAP log: `{sim['log']}` (replay: `machgust replay {sim['log']}`).", "",
           "## Files", "", *(f"- {kind}: " + ", ".join(f"`{Path(f).relative_to(out)}`" for f in paths)
                             for kind, paths in written.items() if paths), ""]
    return "\n".join(md)


def grid_check(sc: Scenario, aero_summary: dict[str, Any], coupled: PsdAnalysis,
               alone: PsdAnalysis) -> dict[str, Any]:
    """Return ``run``'s grid verdict: :func:`machgust.campaigns.converge.coarser_check` (JSON-able), or the full
    study at the scenario's resolution and finer when it gives a box chord instead of a count."""
    from machgust.campaigns.converge import coarser_check, convergence_study, study_result, study_values

    steady = aero_summary["steady"]
    own = study_values(steady["CL_alpha"], steady["CM_alpha"], coupled, alone)
    study = coarser_check(sc, own, aero_summary["boxes"]["box_chord_m"])
    method = GRID_CHECK_METHOD
    if study is None:
        study, method = convergence_study(sc), "`machgust converge` at the default box counts"
    return {"method": method, **study_result(study)}


def grid_check_md(check: dict[str, Any]) -> list[str]:
    """Return the report's grid-convergence section (markdown lines)."""
    w = check["worst"]
    verdict = "converged" if check["converged"] else "NOT converged"
    return [f"## Grid convergence: {verdict} to {100 * check['tolerance']:g} %", "",
            f"Check: {check['method']}, at {', '.join(map(str, check['boxes']))} chordwise boxes. "
            f"Worst output: {w['name']} (error estimate {100 * w['error_estimate']:.2f} %).", "",
            "| output | " + " | ".join(f"{n} boxes" for n in check["boxes"]) + " | error estimate |",
            "|---|" + "---|" * len(check["boxes"]) + "---|",
            *(f"| {n} | " + " | ".join(f"{v:.5g}" for v in o["values"]) + f" | {100 * o['error_estimate']:.2f} %"
              + ("" if o["converged"] else " (not converged)") + " |" for n, o in check["outputs"].items())]
