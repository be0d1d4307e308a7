"""Pipeline commands of the CLI (``aero``, ``gaf``, ``bench``): argument parsing, one call into the
stage, and the JSON result. :mod:`machgust.cli.main` registers them."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from machgust import pipeline
from machgust.errors import InputError


def parse_k_list(text: str) -> tuple[float, ...]:
    """Return the reduced frequencies of ``--k 0,0.05,0.1`` (finite, ≥ 0)."""
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"--k: {text!r} is not a comma-separated list of numbers") from None
    if not values or not all(math.isfinite(v) and v >= 0.0 for v in values):
        raise argparse.ArgumentTypeError(f"--k: {text!r} must list finite reduced frequencies ≥ 0")
    return values


def _progress(total: int, label: str):
    from tqdm import tqdm

    bar = tqdm(total=total, desc=label, unit="k", disable=None, leave=False)
    return bar, bar.update


def complex_pair(z: complex) -> list[float]:
    return [float(np.real(z)), float(np.imag(z))]


# --------------------------------------------------------------------------- aero


def add_aero_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--k", type=parse_k_list, default=None, help="reduced frequencies ω·c_ref/(2U), e.g. 0,0.05,0.1")
    p.add_argument("--no-interference", action="store_true",
                   help="solve each component alone (no interference between upstream and downstream surfaces)")


def run_aero(args: argparse.Namespace) -> dict[str, Any]:
    """Return rigid-body steady and unsteady coefficients of the scenario's configuration."""
    bar, tick = _progress(len(pipeline.stages.aero_k(args.scenario, args.k)) + 1, "aero")
    try:
        return pipeline.aero_coefficients(args.scenario, args.k, interference=False if args.no_interference else None,
                                          progress=tick).summary()
    finally:
        bar.close()


def human_aero(r: dict[str, Any]) -> str:
    b, st = r["boxes"], r["steady"]
    lines = [
        f"Mach {r['mach']:g} (beta {r['beta']:.4f}); boxes: {b['wing']} wing, {b['diaphragm']} diaphragm, "
        f"{b['wake']} wake (box chord {b['box_chord_m']:.4g} m); interference {'on' if r['interference'] else 'off'}, "
        f"convergence {r['convergence']}",
        f"steady: CL_alpha {st['CL_alpha']:.5f} /rad, CM_alpha {st['CM_alpha']:.5f} /rad, x_cp {st['x_cp_m']:.4f} m",
    ]
    lines += [f"  {s['name']}: CL_alpha {s['CL_alpha']:.5f} /rad" for s in r["surfaces"]]
    lines += [f"  control {key[3:]}: CL {st[key]:.5f}, CM {st['CM_' + key[3:]]:.5f}, CH {st['CH_' + key[3:]]:.5f} /rad"
              for key in st if key.startswith("CL_") and key != "CL_alpha"]
    lines.append(f"{'k':>6} {'CL_pitch':>22} {'CM_pitch':>22} {'CL_plunge':>22} {'CL_gust':>22}")
    for u in r["unsteady"]:
        cells = [f"{complex(*u[key]):22.5f}" for key in ("CL_pitch", "CM_pitch", "CL_plunge", "CL_gust")]
        lines.append(f"{u['k']:6.3f} " + " ".join(cells))
    return "\n".join(lines)


# --------------------------------------------------------------------------- bench


def add_bench_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--repeats", type=int, default=3, help="repeated runs per figure (median reported)")
    p.add_argument("--quick", action="store_true", help="fewer box densities (a smoke run)")


def run_bench(args: argparse.Namespace) -> dict[str, Any]:
    """Return measured timings of each pipeline stage for the scenario."""
    from machgust.bench import bench_all

    return bench_all(args.scenario, repeats=args.repeats, quick=args.quick)


def human_bench(r: dict[str, Any]) -> str:
    mb = r["machbox"]
    lines = [f"Mach box ({mb['scenario']}, M {mb['mach']:g}), seconds per reduced frequency (3 columns):",
             f"{'N':>5} {'grid':>10} {'boxes':>7} {'s/k':>9} {'direct s/k':>11} {'speed-up':>9}"]
    for d in mb["densities"]:
        direct = f"{d['s_per_k_direct']:11.4f} {d['speedup_vs_direct']:9.1f}" if "s_per_k_direct" in d else ""
        lines.append(f"{d['chordwise_boxes']:5d} {d['grid'][0]:>4}x{d['grid'][1]:<5} {d['boxes']:7d} "
                     f"{d['s_per_k']:9.4f} {direct}")
    g = mb["goal_run"]
    lines.append(f"cost exponent (time per k ∝ boxes^p): p = {mb['cost_exponent']:.2f}")
    lines.append(f"{g['boxes']} boxes × {g['n_k']} reduced frequencies: {g['seconds']:.2f} s (goal < 10 s)")
    ga = r["gaf"]
    lines.append(f"GAFs, {ga['modes']} modes + gust, {ga['n_k']} k, {ga['boxes']} boxes: {ga['gaf_s']:.2f} s vs "
                 f"Mach-box solves alone {ga['machbox_s']:.2f} s: overhead {100 * ga['overhead']:.1f} % (goal < 20 %)")
    ps = r.get("psd")
    if ps:
        lines.append(f"psd at the scenario's {ps['chordwise_boxes']} boxes: {ps['coupled_s']:.2f} s with interference, "
                     f"{ps['no_interference_s']:.2f} s without (goal ≤ {ps['goal_s']:g} s each)")
    rf = r.get("rfa")
    if rf:
        lines.append(f"rational fit, {rf['modes']} modes + {rf['zones']} gust zones, {rf['n_k']} k: Roger 6 lags "
                     f"{rf['roger_6_lags_s']:.2f} s, 4 lags {rf['roger_4_lags_s']:.2f} s (goal < 2 s); minimum-state "
                     f"reaching the 4-lag error with {rf['minimum_state_states']} states instead of "
                     f"{rf['roger_4_lags_states']}: search {rf['minimum_state_search_s']:.2f} s (goal < 10 s)")
    td = r.get("timedomain")
    if td:
        lines.append(f"time domain ({td['states']} states, {td['zones']} gust zones, dt {td['dt_s']} s, "
                     f"{td['steps']:,} steps): batch {td['batch_s']:.3f} s ({td['batch_path']}; modal recursion "
                     f"{td['batch_modal_s']:.3f} s, dense recursion {td['batch_dense_s']:.3f} s), "
                     f"control.forced_response {td['forced_response_s']:.2f} s "
                     f"(× {td['speedup_vs_forced_response']:.1f}), turbulence {td['turbulence_s']:.3f} s, "
                     f"one step() {td['step_us']:.1f} µs"
                     + ("" if td.get("compiled_step_us") is None else f" (compiled {td['compiled_step_us']:.1f} µs)"))
    gl = r.get("gla")
    if gl:
        lines.append(f"gust-load alleviation: design {gl['design_s']:.2f} s (goal ≤ {gl['goal_design_s']:g} s); closed "
                     f"loop ({gl['states']} states, law of order {gl['controller_order']}, dt {gl['dt_s']:g} s, "
                     f"{gl['steps']:,} steps): batch {gl['batch_s']:.3f} s ({gl['batch_path']}; modal recursion "
                     f"{gl['batch_modal_s']:.3f} s), control.forced_response "
                     f"{gl['forced_response_s']:.2f} s (× {gl['speedup_vs_forced_response']:.1f}, goal ≥ "
                     f"{gl['goal_speedup']:g})")
    cs = r.get("cosim")
    if cs and "problem" in cs:
        lines.append(f"JSBSim co-simulation: {cs['problem']}")
    elif cs:
        lines.append(f"JSBSim co-simulation at dt {cs['dt_s']:.4g} s: {cs['coupled_steps_per_s']:,.0f} coupled "
                     f"steps/s vs {cs['jsbsim_alone_steps_per_s']:,.0f} JSBSim alone: {100 * cs['ratio']:.0f} % "
                     "(goal ≥ 50 %)")
    lg = r.get("logging")
    if lg:
        lines.append(f"MCAP log of a {lg['duration_s']:g}-s run at {1 / lg['dt_s']:g} Hz: {lg['logging_s']:.3f} s vs "
                     f"{lg['simulation_s']:.3f} s of simulation: {100 * lg['overhead']:.0f} % (goal ≤ 50 %); "
                     f"{lg['log_bytes'] / 1e6:.1f} MB; replay {lg.get('replay_s', float('nan')):.2f} s (goal < 3 s)")
    fm = r.get("fmu")
    if fm:
        from machgust.bench.fmu import human_bench_fmu

        lines.append(f"FMU: {fm['problem']}" if "problem" in fm else human_bench_fmu(fm))
    sw = r.get("sweep")
    if sw:
        lines.append(f"sweep, {sw['cases']} psd cases on {sw['workers']} Dask workers: serial "
                     f"{sw['serial_wall_s']:.2f} s, "
                     f"Dask {sw['dask_wall_excl_startup_s']:.2f} s (× {sw['speedup_excl_startup']:.2f}; with the "
                     f"{sw['dask_startup_s']:.1f}-s cluster start-up × {sw['speedup_incl_startup']:.2f}; goal ≥ 1.7), "
                     f"plain processes × {sw['plain_speedup_excl_startup']:.2f}, overhead "
                     f"{sw['overhead_per_case_s']:.3f} s per case, identical tables {sw['identical']}")
    return "\n".join(lines)


# --------------------------------------------------------------------------- gaf


def add_gaf_arguments(p: argparse.ArgumentParser) -> None:
    add_aero_arguments(p)
    p.add_argument("--phase-deg", type=float, default=0.0, help="gust reference phase angle Ωa [deg]")


def run_gaf(args: argparse.Namespace) -> dict[str, Any]:
    """Return Q_ij(k) and Q_ig(k) on the scenario's modes."""
    n_k = len(args.k or args.scenario.aero.reduced_frequencies or ()) or 40
    bar, tick = _progress(n_k, "gaf")
    try:
        return pipeline.gafs(args.scenario, args.k, interference=False if args.no_interference else None,
                             phase_deg=args.phase_deg, progress=tick).summary()
    finally:
        bar.close()


def human_gaf(r: dict[str, Any]) -> str:
    lines = [f"GAFs on {len(r['modes'])} modes at {len(r['k'])} reduced frequencies "
             f"(b_ref {r['b_ref_m']:g} m, q {r['q_pa']:.1f} Pa, interference {'on' if r['interference'] else 'off'})"]
    lines += [f"  {m['name']}: {m['freq_hz']:.3f} Hz" for m in r["modes"]]
    qg = np.asarray(r["Q_gust"])
    lines.append("Q_gust [N per unit W_g/U], plunge row: " + ", ".join(
        f"k={k:.3f}: {qg[i, 0]:.4g}" for i, k in enumerate(r["k"][:: max(1, len(r["k"]) // 5)])))
    return "\n".join(lines)


# --------------------------------------------------------------------------- figures


def add_figures_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="folder for the PNG and CSV files (new or empty)")
    p.add_argument("--surface", default=None, metavar="NAME",
                   help="component (or panel) whose gust force Figs. 4-7 show (default: the component with the "
                        "largest planform area)")


def run_figures(args: argparse.Namespace) -> dict[str, Any]:
    """Write the seed paper's figure analogues for the scenario and return what was written."""

    from machgust.plots.figures import gust_figures
    from machgust.plots.rfa import write_gust_figures

    out = Path(args.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(f"--out: {out} exists and is not an empty folder; choose a new one (nothing is overwritten)")
    out.mkdir(parents=True, exist_ok=True)
    fig = gust_figures(args.scenario, surface=args.surface)
    files = write_gust_figures(fig, out)
    if args.scenario.structure is not None:  # Figs. 10–11 analogues and the load ellipses
        from machgust.plots.psd import write_psd_figures

        coupled = pipeline.psd(args.scenario)
        alone = pipeline.psd(args.scenario, interference=False)
        files += write_psd_figures(coupled.stats, coupled.correlation_pairs, out,
                                   others=[("no interference", alone.stats)])
        from machgust.plots.rfa import write_fit_figures

        tm = pipeline.time_model(args.scenario, dt_s=0.005)
        files += write_fit_figures(tm.continuous, tm.b_ref_m, out)
    return {"out": str(out), "files": [str(f) for f in files], "surface": fig.surface,
            "force_at_zero_frequency_N": complex_pair(fig.force_vs_omega[0])}


def human_figures(r: dict[str, Any]) -> str:
    return f"gust force of Figs. 4-7 on {r['surface']!r}; wrote:\n" + "\n".join(f"  {f}" for f in r["files"])


# --------------------------------------------------------------------------- run


RUN_DURATION_S = 300.0
"""Default record length of ``run``'s time simulation [s]: at the rms check's 95 % interval a few per cent
wide for the lowest modes of a large airplane (about 1 Hz)."""


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--logs", default="logs",
                   help="folder under which the run's own folder <scenario>-<UTC time> is created (default: logs)")
    p.add_argument("--duration-s", type=float, default=RUN_DURATION_S,
                   help=f"time-simulation record length [s] (default: {RUN_DURATION_S:g}; the time step is "
                        "chosen from the scenario's frequency band)")
    p.add_argument("--seed", type=int, default=0, help="seed of the time simulation's turbulence (default: 0)")


def run_run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the scenario end to end (:func:`machgust.pipeline.run`) and return what it wrote."""
    from tqdm import tqdm

    from machgust.pipeline.job import RUN_STAGES

    sys.stderr.write(f"machgust run {args.scenario.name}: writing under {args.logs}\n")
    bar = tqdm(total=len(RUN_STAGES), desc="run", unit="stage", disable=None, leave=False)
    try:
        return pipeline.run(args.scenario, args.logs, duration_s=args.duration_s, seed=args.seed,
                            progress=lambda _stage: bar.update()).summary
    finally:
        bar.close()


def human_run(r: dict[str, Any]) -> str:
    from machgust.report import files_summary

    return "\n".join([
        f"wrote {files_summary(r['files'])} in {r['out']}",
        f"report:  {r['report_md']} (and {r['report_json']})",
        f"plots:   {len(r['files']['plots'])} in {_folder_of(r['files']['plots'])}: "
        + ", ".join(Path(f).stem for f in r["files"]["plots"]),
        "data:    " + ", ".join(Path(f).name for f in r["files"]["data"]),
        f"MCAP log: {r['mcap_log']}",
        "rms check (record vs frequency domain and vs fitted model, 95 % interval): " + ", ".join(
            f"{n} {'ok' if v else 'OUTSIDE'}" for n, v in r["rms_check_within"].items()),
        f"CG acceleration rms per unit sigma_w: {r['cg_accel_rms_g']:.5f} g with interference between the "
        f"surfaces, {r['cg_accel_rms_uncoupled_g']:.5f} g without",
        f"grid: {'converged' if r['grid_converged'] else 'NOT converged'} (worst {r['grid_worst']['name']}, "
        f"error estimate {100 * r['grid_worst']['error_estimate']:.2f} %; see the report)",
    ])


def _folder_of(files: list[str]) -> str:

    return str(Path(files[0]).parent) if files else "-"
