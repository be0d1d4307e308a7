"""``machgust fit`` and ``machgust simulate``: the state-space model and its time-domain runs."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from machgust import pipeline
from machgust.errors import InputError
from machgust.scenario.schema import FT
from machgust.timedomain.model import FIT_METHODS, FIT_RMS_TOLERANCE
from machgust.timedomain.simulation import TURBULENCE_MODELS
from machgust.timedomain.statespace import DEFAULT_LAGS, GUST_FITS

# --------------------------------------------------------------------------- fit


def add_fit_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--method", choices=FIT_METHODS, default="roger",
                   help="roger: least squares, shared optimised lags per row group; roger-minimax: each "
                        "generalized-force row near-minimax with its own lags (slower)")
    p.add_argument("--zone-split", choices=("entering", "receiving"), default="entering",
                   help="gust zones by where the gust enters (default) or by where the pressures act")
    p.add_argument("--lags", type=int, default=DEFAULT_LAGS,
                   help="lag roots (Roger) or aerodynamic states (minimum-state)")
    p.add_argument("--zones", type=int, default=None, help="chordwise gust zones (default from k_max)")
    p.add_argument("--gust-fit", choices=GUST_FITS, default="taps",
                   help="taps: every row's gust part on a tap line through a low-pass (default); zones: the "
                        "gust zones fitted with the modes")
    p.add_argument("--compare", action="store_true",
                   help="also fit Roger with 4 lags and the smallest minimum-state fit reaching its error")


def run_fit(args: argparse.Namespace) -> dict[str, Any]:
    """Return the ``fit`` command's result (keys in docs/cli.md)."""
    return pipeline.fit(args.scenario, method=args.method, n_lags=args.lags, n_zones=args.zones,
                        zone_split=args.zone_split, gust_fit=args.gust_fit, compare=args.compare).summary


def human_fit(r: dict[str, Any]) -> str:
    lags = np.asarray(r["lags"], dtype=float)
    lag_text = (", ".join(f"{g:.4g}" for g in lags) if lags.ndim == 1 else
                "; ".join(", ".join(f"{g:.4g}" for g in row) for row in lags) + " (per row)")
    cols = "motion columns" if r["gust_fit"] == "taps" else "modes and gust zones"
    lines = [f"{r['method']} fit, lags {lag_text}: {r['n_states']} states "
             f"({r['n_aero_states']} aerodynamic), {r['gust_zones']} gust inputs "
             f"({'tap line' if r['gust_fit'] == 'taps' else 'zones'}), stable {r['stable']}",
             f"fit error relative to each element's max ({cols}): max {r['max_rel_error']:.4f}, "
             f"rms {r['rms_rel_error']:.4f}",
             f"the aircraft's GAFs [Q_ij | Q_ig] (gust column with the zones' delays): max "
             f"{r['gaf_max_rel_error']:.4f} of each element's max"]
    if r["gust_rows_max_rel_error"] is not None:
        lines.append(f"the tap line: every row's gust transfer within {r['gust_rows_max_rel_error']:.4f} of its max")
    lines += [f"control {c['name']}: its column of the GAFs within {c['gaf_max_rel_error']:.2g}, of the loads "
              f"{c['load_max_rel_error'] or 0:.2g} (each element's max), hinge row {c['hinge_max_rel_error']:.2g} "
              "(of the row's max)" for c in r.get("controls", [])]
    lines += [f"  pole {p['freq_hz']:8.3f} Hz  zeta {p['damping_ratio']:.4f}" for p in r["poles"][:8]]
    c = r.get("comparison")
    if c:
        ro, ms = c["roger"], c["minimum_state"]
        lines.append(f"Roger, {ro['lags']} optimised lags: {ro['states']} aerodynamic states, max error "
                     f"{ro['max_rel_error']:.4f} of each element's max (heuristic lags "
                     f"{ro['heuristic_max_rel_error']:.4f}), {ro['max_error_rel_matrix']:.5f} of the matrix's max, "
                     f"{ro['fit_s']:.2f} s")
        if ms["states"] is not None:
            lines.append(f"minimum-state reaching it: {ms['states']} states (max error {ms['max_rel_error']:.4f}), "
                         f"search {ms['search_s']:.2f} s")
        else:
            lines.append(f"minimum-state: {ms['problem']}")
    return "\n".join(lines)


# --------------------------------------------------------------------------- simulate


def add_simulate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--duration-s", type=float, default=300.0, help="record length [s]")
    p.add_argument("--dt-s", type=float, default=None,
                   help="time step [s] (default: chosen from the scenario's band; with --gust-csv its step)")
    p.add_argument("--seed", type=int, default=0, help="seed of the numpy Generator (same seed, same bits)")
    p.add_argument("--gust-csv", default=None, help="gust time history, columns t_s,w_mps (instead of turbulence)")
    p.add_argument("--control-csv", default=None,
                   help="control commands, columns t_s and delta_<name>_cmd_rad for some or all [[controls]] "
                        "(the others 0; with --gust-csv on the same times, else no gust)")
    p.add_argument("--controller", default=None, metavar="FILE.json",
                   help="a law of `machgust gla --out` in the loop (turbulence; the step is the law's)")
    p.add_argument("--discrete-gust", default=None, metavar="H_FT",
                   help="1−cos gust gradient distances [ft], comma-separated, or 'sweep' (30…350 ft)")
    p.add_argument("--output-csv", default=None, help="write t_s, w_gust_mps and every output (new file)")
    p.add_argument("--log", default=None, metavar="FILE.mcap", help="write the run log (MCAP; new file)")
    p.add_argument("--turbulence-model", choices=TURBULENCE_MODELS, default="fitted",
                   help="von Kármán in time: the fitted rational filter (default, ≤ 0.25 dB), the MIL-HDBK-1797 "
                        "3rd-order filter, or spectral synthesis of the exact spectrum (offline)")


def run_simulate(args: argparse.Namespace) -> dict[str, Any]:
    """Return the ``simulate`` command's result (keys in docs/cli.md)."""
    if args.discrete_gust and (args.gust_csv or args.control_csv):
        raise InputError("--discrete-gust: give it without --gust-csv and --control-csv")
    sc = args.scenario
    files = {"log_path": args.log, "csv_path": args.output_csv}
    if args.controller:
        from machgust.pipeline.gla import simulate_controller

        if args.gust_csv or args.control_csv or args.discrete_gust:
            raise InputError("--controller: runs turbulence; give it without --gust-csv, --control-csv and "
                             "--discrete-gust")
        if args.log:
            raise InputError("--log: not available with --controller (a replay rebuilds the model from the scenario "
                             "alone)")
        if args.dt_s is not None:
            raise InputError("--dt-s: the step of a --controller run is the controller's")
        return simulate_controller(sc, args.controller, duration_s=args.duration_s, seed=args.seed,
                                   turbulence_model=args.turbulence_model, csv_path=args.output_csv).summary
    if args.control_csv:
        return pipeline.control_history(sc, args.control_csv, gust_csv=args.gust_csv, dt_s=args.dt_s, **files).summary
    if args.discrete_gust:
        return pipeline.discrete_gusts(sc, parse_gradients_ft(args.discrete_gust), dt_s=args.dt_s, **files).summary
    if args.gust_csv:
        return pipeline.gust_history(sc, args.gust_csv, dt_s=args.dt_s, **files).summary
    return pipeline.simulate(sc, duration_s=args.duration_s, seed=args.seed, dt_s=args.dt_s,
                             turbulence_model=args.turbulence_model, **files).summary


def parse_gradients_ft(spec: str) -> list[float] | None:
    """Return the gradient distances [m] of ``--discrete-gust 30,120`` (ft), or None for ``sweep``."""
    if spec == "sweep":
        return None
    try:
        return [float(v) * FT for v in spec.split(",")]
    except ValueError:
        raise InputError(f"--discrete-gust: {spec!r} is not 'sweep' or a list of gradients in ft") from None


def human_simulate(r: dict[str, Any]) -> str:
    if "discrete_gusts" in r:
        lines = ["1-cos gusts (F_g = 1): peak of each output"]
        for g in r["discrete_gusts"]:
            lines.append(f"  H {g['h_ft']:6.1f} ft, U_ds {g['u_ds_mps']:.2f} m/s: " + ", ".join(
                f"{n} {v:.4g}" for n, v in g["peak"].items() if not n.startswith("q_")))
        return "\n".join(lines)
    lines = [f"{r['samples']} samples at dt {r['dt_s']} s, seed {r['seed']}, wall {r['wall_s']:.2f} s"]
    if "sigma_w_mps" in r:
        lines.append("rms: frequency domain (Mach-box GAFs, `machgust psd`), fitted model (this filter and dt), "
                     "record; ok = the record inside its 95 % interval (frequency domain: widened by the fit's "
                     f"{100 * FIT_RMS_TOLERANCE:g} %)")
        lines.append(f"{'output':24s} {'unit':5s} {'freq domain':>11s} {'model':>11s} {'record':>11s} "
                     f"{'rec/fd':>7s} ok   {'rec/model':>9s} ok")
        for n, o in r["outputs"].items():
            if n.startswith("q_"):
                continue
            fd = o.get("rms_frequency_domain")
            fd_text = (f"{fd:11.5g} {'':11s}" if fd is None else f"{fd:11.5g}")
            fd_ok = "   " if fd is None else ("yes" if o["within_frequency_domain"] else "NO ")
            ratio_fd = o.get("ratio_frequency_domain")
            ratio = "" if o["ratio"] is None else f"{o['ratio']:9.4f}"
            lines.append(f"{n:24s} {o['unit']:5s} {fd_text} {o['rms_psd']:11.5g} {o['rms_time']:11.5g} "
                         f"{(ratio_fd if ratio_fd is not None else float('nan')):7.4f} {fd_ok}  "
                         f"{ratio:>9s} {'yes' if o['within'] else 'NO'}")
    return "\n".join(lines)
