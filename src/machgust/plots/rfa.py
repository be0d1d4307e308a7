"""Figures as PNG files (matplotlib, Agg backend); numbers come from the numerical modules."""

from __future__ import annotations

import io as _io
from pathlib import Path

import numpy as np

from machgust.records.files import atomic_write_bytes, atomic_write_text
from machgust.scenario.schema import FT


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    buf = _io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    _figure().close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def _csv(path: Path, header: list[str], columns: list[np.ndarray]) -> Path:
    rows = [",".join(header)]
    for values in zip(*columns, strict=True):
        rows.append(",".join(f"{v:.10g}" for v in values))
    return atomic_write_text(path, "\n".join(rows) + "\n")


def write_gust_figures(fig, out: Path) -> list[Path]:
    """Write the Fig. 4–8 analogues of :class:`machgust.plots.figures.GustFigures` as PNG + CSV into ``out``
    (Figs. 4–7: the force on ``fig.surface``, named in their titles)."""
    plt = _figure()
    written = []
    f4 = fig.force_vs_phase
    written.append(_csv(out / "fig4_gust_force_vs_phase.csv", ["phase_rad", "force_re_N", "force_im_N"],
                        [fig.phase_rad, f4.real, f4.imag]))
    p, ax = plt.subplots(figsize=(5, 5))
    ax.plot(f4.real, f4.imag, "o-")
    for a, z in zip(fig.phase_rad[::4], f4[::4], strict=True):
        ax.annotate(f"Ωa={np.degrees(a):.0f}°", (z.real, z.imag), fontsize=7)
    ax.set_aspect("equal")
    ax.axhline(0, color="0.7", lw=0.5)
    ax.axvline(0, color="0.7", lw=0.5)
    ax.set_xlabel("Re force [N per unit W_g/U]")
    ax.set_ylabel("Im force [N per unit W_g/U]")
    ax.set_title(f"Gust excitation force on {fig.surface!r}, Ω = 0.01 rad/ft")
    written.append(_save(p, out / "fig4_gust_force_vs_phase.png"))

    f5, om = fig.force_vs_omega, fig.omega_radpm
    written.append(_csv(out / "fig5_7_gust_force_vs_frequency.csv",
                        ["omega_radpm", "omega_radpft", "force_re_N", "force_im_N", "magnitude_N", "phase_rad"],
                        [om, om * FT, f5.real, f5.imag, np.abs(f5), np.unwrap(np.angle(f5))]))
    p, (a1, a2) = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
    a1.semilogx(om * FT, np.abs(f5))
    a1.set_ylabel("|force| [N per unit W_g/U]")
    a2.semilogx(om * FT, np.degrees(np.unwrap(np.angle(f5))))
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("gust spatial frequency Ω [rad/ft]")
    lam4 = 2 * np.pi / (4 * fig.overall_length_m) * FT
    for a in (a1, a2):
        a.axvline(lam4, color="0.6", ls="--", lw=0.8)
    a1.set_title(f"Gust excitation force on {fig.surface!r} vs frequency (dashed: wavelength = 4 × overall chord)")
    written.append(_save(p, out / "fig5_7_gust_force_vs_frequency.png"))

    names = list(fig.lift)
    cols = [fig.span_y_m] + [fig.lift[n] for n in names] + [fig.lift_alone[n] for n in names]
    header = ["y_m"] + [f"{n}_coupled_N_per_m" for n in names] + [f"{n}_alone_N_per_m" for n in names]
    written.append(_csv(out / "fig8_lift_distribution.csv", header, cols))
    p, ax = plt.subplots(figsize=(6, 4))
    for n in names:
        line, = ax.plot(fig.span_y_m, fig.lift[n], label=f"{n} (coupled)")
        ax.plot(fig.span_y_m, fig.lift_alone[n], ls=":", color=line.get_color(), label=f"{n} (alone)")
    ax.set_xlabel("y [m]")
    ax.set_ylabel("Re section load [N/m per unit W_g/U]")
    ax.set_title("Real part of the gust load, Ω = 0.01 rad/ft, Ωa = 0")
    ax.legend(fontsize=8)
    written.append(_save(p, out / "fig8_lift_distribution.png"))
    return written


def write_fit_figures(ss, b_ref_m: float, out: Path, max_elements: int = 6) -> list[Path]:
    """Write the aircraft's GAFs [Q_hj | Q_hg] tabulated (Mach box) against the time model ``ss`` (a
    :class:`~machgust.timedomain.statespace.StateSpaceModel`) as realised, its gust column the zones
    summed with their delays, to 1.6 × the table's top, as PNG + CSV (each row normalised by its max);
    ``b_ref_m``: the reference length [m]."""
    from machgust.timedomain.statespace import gaf_element_errors, zones_summed

    plt = _figure()
    table, fa = ss.table, ss.aero
    n_h, gf = table.n_modes, slice(0, table.n_modes + table.n_zones)

    def gaf(m, k):
        return zones_summed(m[:, :n_h, gf], k, table.zones.x_ref_m, b_ref_m, table.zone_columns)

    q = gaf(table.q, table.k)
    k_dense = np.linspace(table.k[0], 1.6 * table.k[-1], 300)
    qf = gaf(fa.table_transfer(table, k_dense, b_ref_m, ss.velocity_mps), k_dense)
    q_tab_fit = fa.table_transfer(table, table.k, b_ref_m, ss.velocity_mps)
    err = gaf_element_errors(table.q[:, :n_h, gf], q_tab_fit[:, :n_h, gf], table.k, table.zones.x_ref_m, b_ref_m, n_h)
    scale = np.abs(q).max(axis=(0, 2))
    scale[scale == 0] = 1.0
    qn, qf = q / scale[None, :, None], qf / scale[None, :, None]
    # The largest elements of the mode block, and the gust column's.
    mag = np.abs(qn).max(axis=0)
    sub = mag[:, :n_h]
    order = np.dstack(np.unravel_index(np.argsort(-sub, axis=None), sub.shape))[0]
    picks = [(int(i), int(j)) for i, j in order[: max_elements // 2]]
    picks += [(int(i), n_h) for i in np.argsort(-mag[:, n_h])[: max_elements - len(picks)]]
    fig, axes = plt.subplots(len(picks), 1, figsize=(6, 2.0 * len(picks)), sharex=True)
    cols = [table.k]
    header = ["k"]
    for ax, (i, j) in zip(np.atleast_1d(axes), picks, strict=True):
        ax.plot(table.k, qn[:, i, j].real, "o", ms=3, label="Re (Mach box)")
        ax.plot(table.k, qn[:, i, j].imag, "s", ms=3, label="Im (Mach box)")
        ax.plot(k_dense, qf[:, i, j].real, "-", lw=1, label="Re (time model)")
        ax.plot(k_dense, qf[:, i, j].imag, "-", lw=1, label="Im (time model)")
        ax.axvline(table.k[-1], color="0.6", lw=0.8, ls=":")
        kind = "mode" if j < n_h else "gust"
        ax.set_ylabel(f"Q[{i},{j}]", fontsize=8)
        ax.set_title(f"row {i}, column {j} ({kind}): max error {err[i, j]:.3g} of its max", fontsize=8)
        cols += [qn[:, i, j].real, qn[:, i, j].imag]
        header += [f"q_{i}_{j}_re", f"q_{i}_{j}_im"]
    np.atleast_1d(axes)[0].legend(fontsize=6, ncol=4)
    np.atleast_1d(axes)[-1].set_xlabel("reduced frequency k (dotted: the table's top)")
    return [_csv(out / "fit_elements.csv", header, cols), _save(fig, out / "fit_elements.png")]
