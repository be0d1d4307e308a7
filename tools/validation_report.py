"""Compute machgust's validation figures afresh and write them to docs/validation.md.

    python tools/validation_report.py [--quick] [--out docs/validation.md]

Every figure is computed when the script runs, nothing is copied from elsewhere:

1. Mach-box influence coefficients against nested adaptive quadrature of the kernel (seed eq. 3).
2. Steady lift-curve slopes of rectangles and of delta wings with subsonic and supersonic leading
   edges against exact linear theory (``machgust.aero.theory``), at several box counts, with the
   plain method and with the default convergence treatment.
3. The oscillating 2-D flat plate (pitch, plunge, gust) against the exact reduced kernel, its
   low-frequency expansion, and the piston-theory limit.
4. The seed scenario's time-domain record against its frequency-domain rms (``machgust simulate``).
5. The seed scenario's grid convergence (``machgust converge``).
6. The pipeline's speed (``machgust bench`` on the supersonic transport).

Sections 4–6 run the command line in a subprocess (``python -m machgust ... --json``), as a user
would. ``--quick`` uses fewer box counts, a shorter record, coarser grids for the convergence study
and ``bench --quick``: a smoke run of about four minutes. The full run takes longer, most of it in
the bench (17 minutes on two cores shared with other jobs).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import scipy
from scipy import integrate

from machgust import __version__
from machgust.aero import coefficients as aero
from machgust.aero import machbox, theory
from machgust.aero.geometry import build_grid

ROOT = Path(__file__).resolve().parents[1]
SEED = "scenarios/seed_wing_tail_m25.toml"
SST = "scenarios/sst_m27.toml"  # the bench scenario of the Makefile


@dataclass(frozen=True)
class Panel:
    """A trapezoidal panel with the fields the Mach box reads (as a scenario's ``[[surfaces]]``)."""

    name: str
    component: str
    root_le_m: tuple[float, float]
    root_chord_m: float
    tip_chord_m: float
    semispan_m: float
    le_sweep_rad: float

    @property
    def area_both_m2(self) -> float:
        return (self.root_chord_m + self.tip_chord_m) * self.semispan_m


def rectangle(mach: float, beta_a: float) -> Panel:
    """Return the unit-chord rectangle of βA = ``beta_a`` at ``mach``."""
    beta = math.sqrt(mach * mach - 1.0)
    return Panel("rectangle", "rectangle", (0.0, 0.0), 1.0, 1.0, beta_a / (2.0 * beta), 0.0)


def delta(mach: float, m: float) -> Panel:
    """Return the unit-root-chord delta of m = β·cot Λ = ``m`` (m < 1: subsonic leading edge)."""
    beta = math.sqrt(mach * mach - 1.0)
    cot = m / beta
    return Panel("delta", "delta", (0.0, 0.0), 1.0, 0.0, cot, math.atan(1.0 / cot))


def pct(x: float) -> str:
    return f"{100.0 * x:+.2f} %"


def table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return out


def g(x: float | None, digits: int = 5) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{x:.{digits}g}"


# --------------------------------------------------------------------------- 1. influence coefficients


def quadrature_coefficient(i: int, j: int, kbar: float, mach: float) -> complex:
    """Return C(i, j) by nested adaptive quadrature of the kernel over box (i, j) ∩ Mach cone."""
    a, km = kbar * mach * mach, kbar * mach
    xlo, xhi = max(i - 0.5, 0.0), i + 0.5

    def inner(x: float, part: int) -> float:
        lo, hi = max(j - 0.5, -x), min(j + 0.5, x)
        if hi <= lo:
            return 0.0
        val = integrate.quad(lambda t: math.cos(km * x * math.cos(t)), math.asin(lo / x), math.asin(hi / x),
                             epsabs=1e-14, epsrel=1e-13)[0]
        v = np.exp(-1j * a * x) * val
        return v.real if part == 0 else v.imag

    pts = [p for p in (j - 0.5, j + 0.5) if xlo < p < xhi] or None
    re, im = (integrate.quad(inner, xlo, xhi, args=(part,), points=pts, epsabs=1e-14, epsrel=1e-13, limit=200)[0]
              for part in (0, 1))
    return (re + 1j * im) / math.pi


def section_coefficients() -> list[str]:
    kbar, mach = 0.3, 2.0
    c = machbox.influence_coefficients(30, 30, kbar, mach)
    rows = []
    for i, j in ((0, 0), (1, 0), (1, 1), (3, 2), (10, 9), (10, 10), (25, 12)):
        ref = quadrature_coefficient(i, j, kbar, mach)
        rows.append((f"({i}, {j})", f"{c[i, j].real:+.12f} {c[i, j].imag:+.12f}i", f"{abs(c[i, j] - ref):.1e}"))
    steady = machbox.steady_coefficients(40, 40)
    low = machbox.influence_coefficients(40, 40, 1e-12, mach)
    return [
        "## 1. Influence coefficients",
        "",
        "`machgust.aero.machbox.influence_coefficients` (Jacobi–Anger series across the span, cosine-mapped "
        "Gauss rule along the stream) against nested adaptive quadrature (scipy `quad`) of the kernel of "
        f"seed eq. (3) over the box ∩ Mach cone, at k̄ = ω·dx/(Uβ²) = {kbar}, M = {mach}, per offset "
        "(ν, μ) of receiving from sending box:",
        "",
        *table(("offset (ν, μ)", "C (series)", "abs. difference"), rows),
        "",
        "The oscillatory path at k̄ = 1e-12 against the steady closed form (arcsin/arccosh), 40 × 40 offsets: "
        f"max abs. difference {np.abs(low - steady).max():.1e}.",
    ]


# --------------------------------------------------------------------------- 2. steady 3-D


def steady_slope(panel: Panel, mach: float, n: int, convergence: str) -> aero.RigidCoefficients:
    setup = aero.build_aero([panel], mach, 0.5, chordwise_boxes=n, convergence=convergence)
    return aero.rigid_coefficients(setup, [], panel.area_both_m2, 0.0, 1.0)


def section_steady(boxes: Sequence[int]) -> list[str]:
    cases = [
        ("rectangle βA = 1, M 2", rectangle(2.0, 1.0), 2.0),
        ("rectangle βA = 2, M 2", rectangle(2.0, 2.0), 2.0),
        ("rectangle βA = 4, M 2", rectangle(2.0, 4.0), 2.0),
        ("delta m = 0.24 (subsonic LE), M 1.2", delta(1.2, 0.24), 1.2),
        ("delta m = 0.4 (subsonic LE), M 2", delta(2.0, 0.4), 2.0),
        ("delta m = 0.7 (subsonic LE), M 2", delta(2.0, 0.7), 2.0),
        ("delta m = 0.81 (subsonic LE), M 2.7", delta(2.7, 0.81), 2.7),
        ("delta m = 1.5 (supersonic LE), M 2", delta(2.0, 1.5), 2.0),
    ]
    header = ["case", "exact CLα [1/rad]"]
    for n in boxes:
        header += [f"N = {n} plain", f"N = {n} default"]
    rows = []
    for label, panel, mach in cases:
        if panel.name == "rectangle":
            exact = float(theory.rectangle_cla(mach, 2.0 * panel.semispan_m / panel.root_chord_m))
        else:
            exact = float(theory.delta_cla(mach, panel.le_sweep_rad))
        row = [label, f"{exact:.5f}"]
        for n in boxes:
            plain = steady_slope(panel, mach, n, "none")
            default = steady_slope(panel, mach, n, "richardson")
            mark = "*" if default.gate is not None and default.gate.extrapolated else ""
            row += [pct(plain.cl_alpha / exact - 1.0), pct(default.cl_alpha / exact - 1.0) + mark]
        rows.append(row)
    return [
        "## 2. Steady lift-curve slopes against exact theory",
        "",
        "Relative error of CLα against exact linear theory (`machgust.aero.theory`): rectangle (βA ≥ 1) "
        "(4/β)(1 − 1/(2βA)); delta with m = β·cot Λ: 4/β for a supersonic leading edge (m ≥ 1), "
        "2π·cot Λ / E(√(1 − m²)) for a subsonic one (the Evvard diaphragm carries it). N is the number of "
        "chordwise boxes; *plain*: `aero.convergence = \"none\"`; *default*: `\"richardson\"` with its gate, "
        "\\* where the gate extrapolated.",
        "",
        *table(header, rows),
    ]


# --------------------------------------------------------------------------- 3. 2-D plate, piston theory


def strip_coefficients(mach: float, ks: Sequence[float], n: int = 40, x_ref: float = 0.0) -> np.ndarray:
    """Return section CL, CM, complex (n_k, 2, 3) for pitch, plunge, gust, of the root strip of a
    rectangle whose tip Mach cone misses the root strip (a 2-D section of the Mach box)."""
    beta = math.sqrt(mach * mach - 1.0)
    panel = Panel("w", "w", (0.0, 0.0), 1.0, 1.0, 1.2 / beta, 0.0)
    setup = aero.build_aero([panel], mach, 0.5, chordwise_boxes=n, convergence="none")
    dy = setup.grid.dy

    def shapes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x = np.asarray(x, float)
        on = np.broadcast_to((np.asarray(y) < dy).astype(float), x.shape)
        return np.stack([np.stack([on, -(x - x_ref) * on]), np.stack([0 * on, -on])])

    f = aero.force_integrals(setup, ks, aero.rigid_upwash(x_ref, 1.0), shapes)
    return f.total / (2.0 * dy)


def section_plate() -> list[str]:
    ks = (0.05, 0.2, 0.5)
    rows = []
    for mach in (1.2, 2.0, 3.0, 5.0):
        got = strip_coefficients(mach, ks, x_ref=0.5)
        for c, motion in enumerate(theory.MOTIONS):
            err_cl, err_cm = 0.0, 0.0
            for ik, k in enumerate(ks):
                cl, cm = theory.plate2d_coefficients(mach, k, motion, 0.5)
                err_cl = max(err_cl, abs(got[ik, 0, c] - cl) / abs(cl))
                err_cm = max(err_cm, abs(got[ik, 1, c] - cm) / max(abs(cm), 0.05 * abs(cl)))
            rows.append((f"{mach:g}", motion, f"{100 * err_cl:.3f} %", f"{100 * err_cm:.3f} %"))
    mach, a0, k = 2.0, 0.25, 0.01
    beta = math.sqrt(mach * mach - 1.0)
    m = (mach**2 - 2.0) / (mach**2 - 1.0)
    low = strip_coefficients(mach, [k], x_ref=a0)[0, 0, 0]
    expansion = (4.0 / beta) * (1.0 + 2j * k * (m / 2.0 - a0))
    gaps = []
    for mach_p in (10.0, 20.0):
        beta_p = math.sqrt(mach_p * mach_p - 1.0)
        panel = Panel("w", "w", (0.0, 0.0), 1.0, 1.0, 1.2 / beta_p, 0.0)
        grid = build_grid([panel], mach_p, chordwise_boxes=40)
        xc, yc = grid.centres()
        w = aero.rigid_upwash(0.5, 1.0)(xc, yc, 0.2 / 0.5)
        sol = machbox.solve(grid, w, 0.2, 0.5)
        dcp = sol.dcp()[2:-2, 0, 0]
        piston = theory.piston_dcp(mach_p, w[2:-2, 0, 0])
        gaps.append(float(np.max(np.abs(dcp - piston)) / np.max(np.abs(piston))))
    return [
        "## 3. Oscillating 2-D flat plate and the piston-theory limit",
        "",
        "Section CL and CM of the root strip of a rectangle whose tip Mach cones miss it (N = 40, plain), "
        "pitch about mid-chord, plunge and gust, against the exact 2-D solution of the reduced kernel "
        "(`machgust.aero.theory.plate2d_coefficients`, adaptive quadrature). Largest relative error over "
        f"k = {', '.join(map(str, ks))} (CM relative to max(|CM|, 0.05·|CL|)):",
        "",
        *table(("M", "motion", "CL error", "CM error"), rows),
        "",
        f"Low-frequency expansion, pitch about a₀ = {a0} c at M {mach:g}, k = {k}: "
        f"CL = (4/β)[1 + 2ik(m/2 − a₀)], m = (M² − 2)/(M² − 1): real part {pct(low.real / expansion.real - 1)}, "
        f"imaginary part {pct(low.imag / expansion.imag - 1)}.",
        "",
        "Piston theory ΔCp = (4/M)·w/U, pitch at k = 0.2, interior boxes of the root strip: largest gap "
        f"{100 * gaps[0]:.2f} % of the peak at M 10, {100 * gaps[1]:.2f} % at M 20 (exact theory differs from "
        "piston theory by about (2k + 2k²)/M², so the gap shrinks like 1/M²).",
    ]


# --------------------------------------------------------------------------- 4–6: the command line


class CommandFailed(RuntimeError):
    pass


def machgust(args: Sequence[str]) -> tuple[dict[str, Any], str, float]:
    """Run ``python -m machgust <args> --json`` at the repository root; return (result, command, seconds)."""
    shown = "machgust " + " ".join(args) + " --json"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "machgust", *args, "--json"], cwd=ROOT, capture_output=True,
                          text=True, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["(no message)"]
        raise CommandFailed(f"`{shown}` exited with {proc.returncode}: {tail[0]}")
    return json.loads(proc.stdout), shown, wall


def section_time_domain(duration_s: float) -> list[str]:
    r, shown, wall = machgust(["simulate", SEED, "--duration-s", f"{duration_s:g}", "--seed", "1"])
    rows = []
    for name, o in r["outputs"].items():
        if "rms_frequency_domain" not in o:
            continue
        lo, hi = o["ci95_frequency_domain"]
        rows.append((name, o["unit"], g(o["rms_frequency_domain"]), g(o["rms_psd"]), g(o["rms_time"]),
                     f"{o['ratio_frequency_domain']:.4f}", f"[{lo:.4g}, {hi:.4g}]",
                     "yes" if o["within_frequency_domain"] else "NO",
                     "yes" if o["within"] else "NO"))
    return [
        "## 4. Time domain against the frequency domain (seed scenario)",
        "",
        f"`{shown}` ({wall:.0f} s): a {r['samples'] * r['dt_s']:g}-s von Kármán record of the fitted state-space "
        f"model ({r['samples']} samples at dt = {r['dt_s']} s), started from its stationary covariance. Step: "
        f"{r['dt_reason']}. *frequency domain*: `machgust psd`'s rms (Mach-box GAFs, no rational fit); "
        "*fitted model*: the exact stationary rms of the discrete model under the same filter; *record*: the "
        "record's rms. The 95 % interval of a record's rms is centred on the frequency-domain rms and widened by "
        "the fit's stated 2 %; *within (model)* uses the interval around the fitted model's rms. Per unit σ_w.",
        "",
        *table(("output", "unit", "frequency domain", "fitted model", "record", "record / freq. domain",
                "95 % interval", "within (freq. domain)", "within (model)"), rows),
    ]


def section_convergence(boxes: str | None) -> list[str]:
    args = ["converge", SEED] + (["--boxes", boxes] if boxes else [])
    r, shown, wall = machgust(args)
    counts = r["boxes"]
    rows = []
    for name, o in r["outputs"].items():
        rows.append([name, *(g(v) for v in o["values"]), g(o["best"]) + ("*" if o["extrapolated"] else ""),
                     pct(o["error_estimate"]).lstrip("+"), "yes" if o["converged"] else "NO"])
    w = r["worst"]
    verdict = "converged" if r["converged"] else "NOT converged"
    return [
        "## 5. Grid convergence (seed scenario)",
        "",
        f"`{shown}` ({wall:.0f} s): the rigid coefficients, the psd rms with and without interference and the "
        f"p-k roots at {', '.join(map(str, counts))} chordwise boxes (the scenario's own: {r['own_boxes']}). "
        "*best*: the finest grid's value, or Richardson's extrapolation of the two finest (\\*) where the three "
        "finest pass the Mach box's gate; *error*: the error estimate of the scenario's own value (against the "
        "best estimate, or the last change where the scenario's grid is the finest and not extrapolated). "
        f"Verdict at a tolerance of {100 * r['tolerance']:g} %: **{verdict}**, worst "
        f"`{w['name']}` ({100 * w['error_estimate']:.2f} %).",
        "",
        *table(["output", *(f"N = {n}" for n in counts), "best", "error", "converged"], rows),
    ]


def section_bench(quick: bool) -> list[str]:
    r, shown, wall = machgust(["bench", SST, "--repeats", "1", *(["--quick"] if quick else [])])
    lines = [
        "## 6. Speed (`machgust bench`)",
        "",
        f"`{shown}` ({wall:.0f} s), on the supersonic transport (the scenario of `make bench`; its structure, "
        "fit and JSBSim aircraft are the largest shipped). Measurements, not pass/fail gates: the machine's "
        "load shows in them (see the header). Goals are those the bench states.",
        "",
    ]
    mb = r["machbox"]
    rows = [(d["chordwise_boxes"], f"{d['grid'][0]} × {d['grid'][1]}", d["boxes"], f"{d['s_per_k']:.4f}",
             f"{d['s_per_k_direct']:.4f}" if "s_per_k_direct" in d else "–",
             f"{d['speedup_vs_direct']:.1f}" if "speedup_vs_direct" in d else "–") for d in mb["densities"]]
    gr = mb["goal_run"]
    lines += [
        "Mach box, seconds per reduced frequency (pitch, plunge and gust columns solved together; the peer is "
        "direct summation of the same march):",
        "",
        *table(("chordwise boxes", "grid", "boxes in the solution", "s per k", "direct summation s per k",
                "speed-up"), rows),
        "",
        f"Cost exponent (time per k ∝ boxes^p): p = {mb['cost_exponent']:.2f}. {gr['boxes']:,} boxes × "
        f"{gr['n_k']} reduced frequencies: {gr['seconds']:.2f} s (goal < {gr['goal_seconds']:g} s).",
        "",
    ]
    rows = []
    ga = r["gaf"]
    rows.append((f"GAFs, {ga['modes']} modes + gust, {ga['n_k']} k, {ga['boxes']:,} boxes, against the Mach-box "
                 "solves alone", f"{ga['gaf_s']:.2f} s vs {ga['machbox_s']:.2f} s: overhead "
                 f"{100 * ga['overhead']:+.0f} %", f"< {100 * ga['goal_overhead']:g} %"))
    if "psd" in r:
        ps = r["psd"]
        rows.append((f"whole PSD analysis at the scenario's {ps['chordwise_boxes']} boxes, with / without "
                     "interference", f"{ps['coupled_s']:.2f} s / {ps['no_interference_s']:.2f} s",
                     f"≤ {ps['goal_s']:g} s"))
    if "rfa" in r:
        rf = r["rfa"]
        rows.append((f"Roger fit, {rf['modes']} modes + {rf['zones']} gust zones, {rf['n_k']} k, optimised lags: "
                     "6 / 4 lags", f"{rf['roger_6_lags_s']:.2f} s / {rf['roger_4_lags_s']:.2f} s",
                     f"< {rf['goal_roger_s']:g} s"))
        rows.append((f"minimum-state search reaching the 4-lag Roger error ({rf['minimum_state_states']} states "
                     f"instead of {rf['roger_4_lags_states']})", f"{rf['minimum_state_search_s']:.2f} s",
                     f"< {rf['goal_minimum_state_s']:g} s"))
    if "timedomain" in r:
        td = r["timedomain"]
        rows.append((f"batch turbulence record, {td['states']} states, {td['steps']:,} steps at {td['dt_s']} s "
                     f"({td['batch_path']} path, set-up {td['batch_setup_s']:.2f} s once per model; modal recursion "
                     f"{td['batch_modal_s']:.3f} s, dense recursion {td['batch_dense_s']:.3f} s)",
                     f"{td['batch_s']:.3f} s", "–"))
        rows.append(("the same steps through `control.forced_response`",
                     f"{td['forced_response_s']:.2f} s: batch × {td['speedup_vs_forced_response']:.1f}", "–"))
        rows.append(("turbulence generation (fitted von Kármán filter), same steps", f"{td['turbulence_s']:.3f} s",
                     "–"))
        step = f"{td['step_us']:.1f} µs" + ("" if td.get("compiled_step_us") is None else
                                           f" / {td['compiled_step_us']:.1f} µs")
        rows.append(("one `Stepper.step()` (Python) / the compiled step", step, "–"))
    if "gla" in r:
        gl = r["gla"]
        rows.append(("gust-load-alleviation design (`machgust gla`)", f"{gl['design_s']:.2f} s",
                     f"≤ {gl['goal_design_s']:g} s"))
        rows.append((f"closed-loop turbulence record, {gl['states']} states, {gl['steps']:,} steps at {gl['dt_s']:g} s "
                     f"({gl['batch_path']} path; modal recursion {gl['batch_modal_s']:.3f} s), against "
                     "`control.forced_response` on the same loop", f"{gl['batch_s']:.3f} s vs "
                     f"{gl['forced_response_s']:.2f} s: × {gl['speedup_vs_forced_response']:.1f}",
                     f"≥ {gl['goal_speedup']:g}×"))
    if "cosim" in r:
        cs = r["cosim"]
        rows.append((f"JSBSim co-simulation ({cs['aircraft']} aircraft, dt {cs['dt_s']:g} s) against JSBSim alone",
                     f"{cs['coupled_steps_per_s']:,.0f} vs {cs['jsbsim_alone_steps_per_s']:,.0f} steps/s: "
                     f"{100 * cs['ratio']:.0f} %", f"≥ {100 * cs['goal_ratio']:g} %"))
    if "logging" in r:
        lg = r["logging"]
        rows.append((f"MCAP logging of a {lg['duration_s']:g}-s run ({lg['samples']:,} samples) against its "
                     "simulation", f"{lg['logging_s']:.3f} s vs {lg['simulation_s']:.3f} s: "
                     f"{100 * lg['overhead']:.0f} %; {lg['log_bytes'] / 1e6:.1f} MB",
                     f"≤ {100 * lg['goal_overhead']:g} %"))
        if "replay_s" in lg:
            rows.append(("replay of that log", f"{lg['replay_s']:.2f} s, identical: {lg['replay_identical']}",
                         f"< {lg['goal_replay_s']:g} s"))
    if "fmu" in r:
        fm = r["fmu"]
        if "problem" in fm:
            rows.append(("FMU", fm["problem"], "–"))
        else:
            ch = fm["c_host"]
            rows.append((f"FMU in the C host ({fm['states']} states, {ch['n_steps']:,} steps)",
                         f"{ch['steps_per_s']:,.0f} steps/s (CPU {ch['steps_per_s_cpu']:,.0f})",
                         f"≥ {fm['goal_c_host_steps_per_s']:,.0f}"))
            fp = fm.get("fmpy") or {}
            if "simulate_fmu_steps_per_s" in fp:
                rows.append(("the same FMU through fmpy (`simulate_fmu` / a slave loop)",
                             f"{fp['simulate_fmu_steps_per_s']:,.0f} / {fp['slave_loop_steps_per_s']:,.0f} steps/s",
                             "–"))
    if "sweep" in r:
        sw = r["sweep"]
        rows.append((f"sweep of {sw['cases']} psd cases, serial against {sw['workers']} Dask workers",
                     f"{sw['serial_wall_s']:.2f} s vs {sw['dask_wall_excl_startup_s']:.2f} s: "
                     f"× {sw['speedup_excl_startup']:.2f} (with the {sw['dask_startup_s']:.1f}-s start-up "
                     f"× {sw['speedup_incl_startup']:.2f}); tables identical: {sw['identical']}", "–"))
    lines += ["Other stages:", "", *table(("figure", "measured", "goal"), rows)]
    return lines


# --------------------------------------------------------------------------- report


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.strip()
        return out + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer grids, a shorter record, bench --quick")
    parser.add_argument("--out", default=str(ROOT / "docs" / "validation.md"), help="the Markdown file to write")
    args = parser.parse_args(argv)

    started = datetime.now(UTC)
    load_start = os.getloadavg()
    t0 = time.perf_counter()
    sections: list[list[str]] = []
    failures: list[str] = []
    steps = [
        ("1. Influence coefficients", section_coefficients),
        ("2. Steady lift-curve slopes", lambda: section_steady((20, 40) if args.quick else (20, 40, 80))),
        ("3. Oscillating 2-D flat plate", section_plate),
        ("4. Time domain against the frequency domain", lambda: section_time_domain(120.0 if args.quick else 600.0)),
        ("5. Grid convergence", lambda: section_convergence("30,45" if args.quick else "40,90")),
        ("6. Speed", lambda: section_bench(args.quick)),
    ]
    for label, step in steps:
        ts = time.perf_counter()
        print(f"validation: {label} ...", file=sys.stderr, flush=True)
        try:
            sections.append(step())
        except CommandFailed as exc:
            failures.append(f"{label}: {exc}")
            sections.append([f"## {label}", "", f"Not computed: {exc}"])
        print(f"validation: {label} done in {time.perf_counter() - ts:.0f} s", file=sys.stderr, flush=True)
    elapsed = time.perf_counter() - t0
    load_end = os.getloadavg()

    command = "python tools/validation_report.py" + (" --quick" if args.quick else "")
    head = [
        "# Validation",
        "",
        "<!-- Generated by tools/validation_report.py; edit the script, not this file. -->",
        "",
        f"Generated by `{command}` on {started:%Y-%m-%d %H:%M} UTC in {elapsed / 60:.1f} min: machgust "
        f"{__version__}, commit {git_commit()}; Python {platform.python_version()}, numpy {np.__version__}, "
        f"scipy {scipy.__version__}; {platform.system()} {platform.machine()}, {os.cpu_count()} cores, load "
        f"average {load_start[0]:.1f} at the start and {load_end[0]:.1f} at the end (other jobs share the "
        "machine: timings are indicative).",
        "",
        "Every figure below was computed by that run. The tests (`make test`) hold the bounds that matter "
        "(tests/test_machbox.py, tests/test_theory.py, tests/test_converge.py, tests/test_time_frequency.py); "
        "this page shows the numbers. Methods: [method.md](method.md); units and signs: "
        "[conventions.md](conventions.md).",
        "",
    ]
    text = "\n".join(head + [line for s in sections for line in (*s, "")]).rstrip() + "\n"
    Path(args.out).write_text(text, encoding="utf-8")
    print(f"validation: wrote {args.out} ({elapsed:.0f} s)", file=sys.stderr)
    for f in failures:
        print(f"validation: FAILED {f}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
