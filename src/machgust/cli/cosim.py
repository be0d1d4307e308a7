"""``machgust cosim`` and ``machgust jsbsim-aircraft``: JSBSim co-simulation and the generated aircraft."""

from __future__ import annotations

import argparse
from typing import Any

from machgust import pipeline
from machgust.errors import InputError


def add_aircraft_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--out", required=True, metavar="DIR", help="folder for aircraft/ and engine/")


def run_aircraft(args: argparse.Namespace) -> dict[str, Any]:
    return pipeline.jsbsim_aircraft(args.scenario, args.out).summary


def human_aircraft(r: dict[str, Any]) -> str:
    a = r["aero"]
    return (f"{r['name']} in {r['aircraft_dir']}: {r['mass_kg'] / 1000:.1f} t, x_cg {r['x_cg_m']:.2f} m; "
            f"CLα {a['cl_alpha']:.3f}, CMα {a['cm_alpha']:.4f}, CMq {a['cm_q']:.3f}, CMα̇ {a['cm_alphadot']:.3f} /rad")


def add_cosim_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--aircraft", default="generated", help="generated (from the scenario) or Concorde (bundled)")
    p.add_argument("--duration-s", type=float, default=60.0, help="run length [s]")
    p.add_argument("--dt-s", type=float, default=None,
                   help="co-simulation step [s] (default 1/120, or the controller's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the turbulence Generator")
    p.add_argument("--discrete-gust", type=float, default=None, metavar="H_FT", help="1−cos gust gradient [ft]")
    p.add_argument("--rigid", action="store_true",
                   help="elastic/unsteady increments off (plain JSBSim through the same loop)")
    p.add_argument("--log", default=None, metavar="FILE.mcap",
                   help="write the run log (MCAP; new file): the block's inputs from JSBSim and its outputs")
    p.add_argument("--controller", default=None, metavar="FILE.json",
                   help="a law from `machgust gla --out` in the block's loop (sampled at its step)")
    p.add_argument("--pilot-csv", default=None, metavar="FILE.csv",
                   help="pilot input: columns t_s,elevator_cmd_norm (JSBSim's pitch command added to the trim's)")
    p.add_argument("--calm", action="store_true", help="no gust (with --pilot-csv: the response to the pilot alone)")


def run_cosim(args: argparse.Namespace) -> dict[str, Any]:
    if args.calm and args.discrete_gust is not None:
        raise InputError("--calm: no gust at all; not with --discrete-gust")
    return pipeline.cosim(args.scenario, aircraft=args.aircraft, duration_s=args.duration_s, dt_s=args.dt_s,
                          seed=args.seed, discrete_gust_h_ft=args.discrete_gust, elastic=not args.rigid,
                          log_path=args.log, controller=args.controller, pilot_csv=args.pilot_csv,
                          gust=not args.calm).summary


def human_cosim(r: dict[str, Any]) -> str:
    t = r["trim"]
    lines = [f"{r['aircraft']}: trim α {t['alpha_deg']:.3f}°, throttle {t['throttle']:.3f}, elevator "
             f"{t['elevator_deg']:.2f}°; {r['steps']} steps at {r['dt_s']:g} s, {r['realtime_factor']:.0f}× real time",
             f"drift: {r['drift']['altitude_ft']:.1f} ft, Mach {r['drift']['mach']:+.5f}"]
    lines += [f"  {n:20s} {o['unit']:4s} rms {o['rms']:.4g} peak {o['peak']:.4g}" for n, o in r["outputs"].items()]
    if r.get("controller"):
        c = r["controller"]
        lines.append(f"controller: order {c['order']}, {', '.join(c['sensors'])} → {', '.join(c['commands'])}")
    if r.get("elevator_control"):
        lines.append(f"JSBSim's elevator moves the block's {r['elevator_control']!r} (peak "
                     f"{r['elevator_peak_deg']:.3g}° from trim)")
    if r.get("log"):
        lines.append(f"log: {r['log']} (replay: machgust replay LOG)")
    return "\n".join(lines)
