"""``machgust gla``: design a gust-load-alleviation law and report the open and closed loop."""

from __future__ import annotations

import argparse
from typing import Any

from machgust.errors import InputError


def _names(spec: str | None, option: str) -> tuple[str, ...] | None:
    if spec is None:
        return None
    names = tuple(n.strip() for n in spec.split(",") if n.strip())
    if not names:
        raise InputError(f"{option}: {spec!r} names nothing; give comma-separated names")
    return names


def add_gla_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--control", default=None, metavar="NAME[,NAME...]",
                   help="the [[controls]] the law drives (default all)")
    p.add_argument("--sensors", default=None, metavar="OUTPUT[,OUTPUT...]",
                   help="outputs the law reads (default cg_accel_g,pilot_accel_g)")
    p.add_argument("--objective", default="pivot_bending_Nm", help="the output whose rms the law lowers")
    p.add_argument("--out", default=None, metavar="FILE.json",
                   help="write the controller (discrete state space with its step; a new file) for "
                        "`simulate --controller`")
    p.add_argument("--plots", default=None, metavar="DIR",
                   help="write the open/closed-loop PSDs and each command's Bode plot with its margins (PNG + CSV)")


def run_gla(args: argparse.Namespace) -> dict[str, Any]:
    """Return the ``gla`` command's result (keys documented at :func:`machgust.pipeline.gla.gla`)."""
    from machgust.pipeline.gla import gla

    return gla(args.scenario, controls=_names(args.control, "--control"), sensors=_names(args.sensors, "--sensors"),
               objective=args.objective, out=args.out, plots_dir=args.plots).summary()


def _db(v: float | None) -> str:
    return "inf" if v is None else f"{v:.1f}"


def human_gla(r: dict[str, Any]) -> str:
    c = r["controller"]
    lines = [f"law: {', '.join(r['sensors'])} -> {', '.join(r['controls'])}, order {c['order']}, dt {c['dt_s']:g} s, "
             f"sensor noise {c['noise']:g}; design {r['design_s']:.2f} s (model {r['model_s']:.1f} s)"
             + (f"; wrote {c['file']}" if c["file"] else ""),
             f"{r['objective']}: rms closed/open {r['objective_ratio']:.3f} (frequency domain, GAF table)"]
    lines.append(f"{'output':26s} {'open':>11s} {'closed':>11s} {'ratio':>7s}   "
                 f"state space: {'open':>11s} {'closed':>11s}")
    for n, o in r["outputs"].items():
        ratio = "" if o["ratio"] is None else f"{o['ratio']:7.3f}"
        lines.append(f"{n:26s} {o['rms_open']:11.5g} {o['rms_closed']:11.5g} {ratio:>7s}                "
                     f"{o['rms_open_state_space']:11.5g} {o['rms_closed_state_space']:11.5g}")
    for m in r["margins"]:
        g, s = m["gaf_plant"], m["state_space"]
        lines.append(f"margins at {m['control']}: gain {_db(g['gain_db'])} dB, phase {_db(g['phase_deg'])}° "
                     f"(GAF plant); {_db(s['gain_db'])} dB, {_db(s['phase_deg'])}° (state space)")
    for lim in r["limits"]:
        use = [f"{k} {lim[f'{k}_limit_use']:.3f}" for k in ("deflection", "rate") if lim[f"{k}_limit_use"] is not None]
        lines.append(f"{lim['name']}: 3 rms / limit at sigma_w 1 m/s: {', '.join(use) or 'no limits given'}")
    p = r["closed_loop_poles"]
    lines.append(f"closed loop stable {p['stable']}, max Re {p['max_real_1_per_s']:.3g} 1/s")
    if r["plots"]:
        lines.append(f"plots: {', '.join(r['plots'])}")
    return "\n".join(lines)
