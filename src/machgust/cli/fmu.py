"""``machgust export-fmu``: the scenario's discrete gust block as an FMI 2.0 / 3.0 co-simulation FMU."""

from __future__ import annotations

import argparse
from typing import Any

from machgust import pipeline


def add_export_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, metavar="PATH.fmu", help="FMU file to write (a new file)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    p.add_argument("--dt-s", type=float, default=None, help="internal time step of the FMU [s] (default 0.005, "
                   "or the controller's)")
    p.add_argument("--controller", default=None, metavar="FILE.json",
                   help="a law from `machgust gla --out` closed around the model inside the FMU")


def run_export(args: argparse.Namespace) -> dict[str, Any]:
    r = pipeline.export_fmu(args.scenario, args.output, fmi_version=args.fmi, dt_s=args.dt_s,
                            controller=getattr(args, "controller", None))
    return {"path": str(r.path), "fmi_version": r.fmi_version, "n_states": r.n_states, "dt_s": r.dt_s,
            "guid": r.guid, "model_identifier": r.model_identifier}


def human_export(r: dict[str, Any]) -> str:
    return (f"wrote {r['path']}: FMI {r['fmi_version']}.0 co-simulation, {r['n_states']} states, "
            f"dt {r['dt_s']:g} s, guid {r['guid']}")
