"""Figures of a gust-load-alleviation law (``machgust gla --plots DIR``): the open- and closed-loop PSDs of
the objective and the sensors, and the Bode plot of each command's loop with its margins.

Every curve comes from the design's own frequency data (:class:`machgust.gla.design.Plants`): the PSDs
from the frequency-domain plant of the GAF table (no rational fit), the loops from that plant and from the
state-space model; each figure has a CSV of its numbers beside it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from machgust.plots.rfa import _csv, _figure, _save


def psd_curves(plants, ctl, names: Sequence[str]) -> tuple[np.ndarray, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """Return f [Hz] (n_ω,) and per output name the open- and closed-loop one-sided PSDs per Hz
    [unit²/Hz] of the GAF plant under its turbulence spectrum (``plants.phi_fd``)."""
    from machgust.gla.loop import close_loop

    fd = plants.fd
    w = plants.omega_fd
    y, _ = close_loop(plants.fd_w, plants.fd_u, ctl.frequency_response(w), [fd.names.index(s) for s in ctl.sensors])
    per_hz = plants.phi_fd * 2.0 * math.pi
    out = {}
    for n in names:
        i = fd.names.index(n)
        out[n] = (np.abs(plants.fd_w[:, i]) ** 2 * per_hz, np.abs(y[:, i]) ** 2 * per_hz)
    return w / (2.0 * math.pi), out


def loop_curves(plants, ctl, channels: Sequence[int]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Return the return ratio of each command in ``channels`` (loop broken there, the others closed) on
    the GAF plant and on the state-space model: {"gaf_plant"|"state_space": (f [Hz], L complex
    (n_channels, n_ω))}."""
    from machgust.gla.loop import return_ratios

    out = {}
    for key, w, pu, names in (("gaf_plant", plants.omega_fd, plants.fd_u, plants.fd.names),
                              ("state_space", plants.omega_ss, plants.ss_u, plants.ss_names)):
        sens = [list(names).index(s) for s in ctl.sensors]
        out[key] = (w / (2.0 * math.pi), return_ratios(pu, ctl.frequency_response(w), sens, list(channels)))
    return out


def write_gla_figures(report, out_dir: str | PathLike[str]) -> list[Path]:
    """Write ``gla_psd.png`` / ``.csv`` (objective and sensors, open and closed loop, per unit σ_w) and
    ``gla_loops.png`` / ``.csv`` (each command's return ratio, gain and phase, margins marked) into
    ``out_dir`` for a :class:`machgust.pipeline.gla.GlaReport`; return the paths written."""
    plants, ctl = report.plants, report.controller
    if plants is None:
        raise ValueError("write_gla_figures: the report holds no plant data")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plt = _figure()
    files: list[Path] = []
    names = [report.objective, *[s for s in ctl.sensors if s != report.objective]]
    f, curves = psd_curves(plants, ctl, names)
    units = dict(zip(plants.fd.names, plants.fd.units, strict=True))
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.6 * len(names)), sharex=True, squeeze=False)
    header, columns = ["f_hz"], [f]
    for ax, n in zip(axes[:, 0], names, strict=True):
        o, c = curves[n]
        ax.loglog(f, o, label="open loop")
        ax.loglog(f, c, label="closed loop")
        ax.set_ylabel(f"PSD [{units[n]}²/Hz]")
        ax.set_title(n, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        header += [f"{n}_open", f"{n}_closed"]
        columns += [o, c]
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("frequency [Hz]")
    fig.suptitle(f"gust-load alleviation: PSD per unit sigma_w (GAF plant, {report.model.gaf_top_hz:.3g}-Hz band)",
                 fontsize=10)
    files += [_save(fig, out / "gla_psd.png"), _csv(out / "gla_psd.csv", header, columns)]

    controls = [e["name"] for e in report.design.evaluation["limits"]]
    loops = loop_curves(plants, ctl, [ctl.commands.index(f"delta_{n}_cmd_rad") for n in controls])
    margins = {m["control"]: m for m in report.design.evaluation["margins"]}
    fig, axes = plt.subplots(2, len(controls), figsize=(5.5 * len(controls), 6), sharex=True, squeeze=False)
    for j, name in enumerate(controls):
        for key, style in (("gaf_plant", "-"), ("state_space", "--")):
            fl, li = loops[key]
            axes[0, j].semilogx(fl, 20 * np.log10(np.abs(li[j])), style, label=key.replace("_", " "))
            axes[1, j].semilogx(fl, np.degrees(np.angle(li[j])), style, label=key.replace("_", " "))
        m = margins[name]["gaf_plant"]
        axes[0, j].axhline(0.0, color="k", lw=0.5)
        axes[1, j].axhline(-180.0, color="k", lw=0.5)
        axes[1, j].axhline(180.0, color="k", lw=0.5)
        if m["gain_hz"] is not None:
            axes[0, j].axvline(m["gain_hz"], color="r", lw=0.7)
        if m["phase_hz"] is not None:
            axes[1, j].axvline(m["phase_hz"], color="g", lw=0.7)
        title = f"{name}: gain margin {_fmt(m['gain_db'], 'dB')}, phase margin {_fmt(m['phase_deg'], '°')}"
        axes[0, j].set_title(title, fontsize=9)
        axes[0, j].set_ylabel("|L| [dB]")
        axes[1, j].set_ylabel("arg L [deg]")
        axes[1, j].set_xlabel("frequency [Hz]")
        for ax in axes[:, j]:
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("loop broken at each command (return ratio L, the other commands closed)", fontsize=10)
    files.append(_save(fig, out / "gla_loops.png"))
    fl, li = loops["gaf_plant"]
    header, columns = ["f_hz"], [fl]
    for j, name in enumerate(controls):
        header += [f"{name}_gain_db", f"{name}_phase_deg"]
        columns += [20 * np.log10(np.abs(li[j])), np.degrees(np.angle(li[j]))]
    files.append(_csv(out / "gla_loops.csv", header, columns))
    return files


def _fmt(v: Any, unit: str) -> str:
    return "none (no crossing)" if v is None else f"{v:.1f} {unit}"
