"""Prototype (not used by machgust): the gust columns of the time model as a delay-line FIR through a low-pass.

The rational fit keeps the motion and control columns of every row; the gust part of each row (the
generalized forces of the modes, the loads, the hinge moments) becomes

    f_r(t) = LPF[ Σ_k h_rk w(t − k Δ) ],   LPF(s) = ω_c² / (s² + √2 ω_c s + ω_c²),

taps on the gust at x = 0 (zones with pure delays, as the time model's zones already are) and two states per
row. The taps h_r are the least-squares fit, with the low-pass divided out, of the GAF table's
T_r(ω) = Σ_z Q_rz(k)/U e^{−iωτ_z} over the band (the zone columns interpolated by cubic splines, the zone
delays applied exactly), continued over [1, transition]·ω_top by the last table value with the zone delays
and a cosine taper, and zero from there to the FIR's Nyquist frequency (weighted by ``--stop-weight``).
The modal accelerations, accelerations, loads (d'Alembert rows) and hinge moments take the new states as the
time model takes the gust columns.

It prints, for the time model as built (Roger) and for the FIR form: each output's rms under the exact
spectrum (continuous model to the Nyquist frequency of ``--dt-s``) over ``machgust psd``'s, its variance
share above the table, and the largest frequency-response error over the band against the frequency-domain
plant from the GAF table.

    .venv/bin/python tools/gust_fir_prototype.py scenarios/sst_m27.toml
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np
from scipy.interpolate import CubicSpline

import machgust as mg
from machgust.pipeline import modal_model_of
from machgust.response.frequency import G0_MPS2
from machgust.response.loads import default_pilot_x_m, inertial_rows
from machgust.response.plant import Actuators, plant_from_table
from machgust.timedomain import statespace as S
from machgust.timedomain.simulation import exact_spectrum_rms


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario")
    p.add_argument("--dt-s", type=float, default=0.002)
    p.add_argument("--fc", type=float, default=1.5, help="low-pass corner / top of the table")
    p.add_argument("--div", type=float, default=6.0, help="tap spacing Δ = 1/(div · top of the table [Hz])")
    p.add_argument("--kernel-s", type=float, default=0.4, help="kernel length beyond the last zone delay [s]")
    p.add_argument("--transition", type=float, default=1.6, help="end of the taper / top of the table")
    p.add_argument("--stop-weight", type=float, default=0.03)
    a = p.parse_args()

    sc = mg.load_scenario(a.scenario)
    psd = mg.psd(sc)
    tm = mg.time_model(sc, dt_s=a.dt_s)
    ss, t = tm.continuous, tm.continuous.table
    fa = ss.aero
    assert fa is not None
    u, b = ss.velocity_mps, sc.reference.b_ref_m
    n_h, n_z, n_l, n_c = t.n_modes, t.n_zones, len(t.load_names), t.n_controls
    zc = np.arange(t.zone_columns.start, t.zone_columns.stop)
    b_lag, d0 = fa.b_lag.copy(), fa.d0.copy()
    b_lag[:, zc] = 0.0
    d0[:, zc] = 0.0
    model = modal_model_of(sc)
    ss2 = S.assemble_free(model, t, replace(fa, b_lag=b_lag, d0=d0), b_ref_m=b, velocity_mps=u,
                          controls=sc.controls)
    rows = [*range(n_h + n_l), *range(t.hinge_rows.start, t.hinge_rows.stop)]
    w_top = float(t.k[-1]) * u / b
    tau_z = t.zones.delays_s(u)
    om_tab = t.k * u / b
    q = t.q[:, rows][:, :, zc] / u
    wc = a.fc * w_top

    def lpf(om):
        s = 1j * om / wc
        return 1.0 / (s * s + math.sqrt(2.0) * s + 1.0)

    dlt = 2 * math.pi / (a.div * w_top)
    n_taps = int(math.ceil((tau_z.max() + a.kernel_s) / dlt)) + 1
    taus = np.arange(n_taps) * dlt
    om_in = np.linspace(0.0, w_top, 4 * om_tab.size)
    t_in = np.einsum("klz,kz->kl", CubicSpline(om_tab, q, axis=0)(om_in), np.exp(-1j * om_in[:, None] * tau_z))
    om_out = np.linspace(1.001 * w_top, math.pi / dlt, 300)
    x = (om_out - w_top) / ((a.transition - 1.0) * w_top)
    taper = np.where(x < 1.0, 0.5 * (1.0 + np.cos(np.pi * np.clip(x, 0.0, 1.0))), 0.0)
    e_in = np.exp(-1j * om_in[:, None] * taus) * lpf(om_in)[:, None]
    e_out = np.exp(-1j * om_out[:, None] * taus) * lpf(om_out)[:, None]
    t_tab = np.einsum("klz,kz->kl", q, np.exp(-1j * om_tab[:, None] * tau_z))
    h = np.zeros((len(rows), n_taps))
    for r in range(len(rows)):
        scale = float(np.abs(t_tab[:, r]).max()) or 1.0
        cont = (np.exp(-1j * om_out[:, None] * tau_z) @ q[-1, r]) * taper
        lhs = np.vstack([e_in, a.stop_weight * e_out])
        rhs = np.r_[t_in[:, r], a.stop_weight * cont] / scale
        h[r] = np.linalg.lstsq(np.vstack([lhs.real, lhs.imag]), np.r_[rhs.real, rhs.imag], rcond=None)[0] * scale

    n_x, n_y, n_g = ss2.a.shape[0], ss2.c.shape[0], len(rows)
    n_cmd = ss2.b.shape[1] - n_z
    A = np.zeros((n_x + 2 * n_g, n_x + 2 * n_g))
    A[:n_x, :n_x] = ss2.a
    B = np.zeros((n_x + 2 * n_g, n_taps + n_cmd))
    B[:n_x, n_taps:] = ss2.b[:, n_z:]
    C = np.zeros((n_y, n_x + 2 * n_g))
    C[:, :n_x] = ss2.c
    D = np.zeros((n_y, n_taps + n_cmd))
    D[:, n_taps:] = ss2.d[:, n_z:]
    for g in range(n_g):
        i = n_x + 2 * g
        A[i, i + 1], A[i + 1, i], A[i + 1, i + 1] = 1.0, -wc * wc, -math.sqrt(2.0) * wc
        B[i + 1, :n_taps] = wc * wc * h[g]
    sel = np.zeros((n_h, n_x + 2 * n_g))
    sel[np.arange(n_h), n_x + 2 * np.arange(n_h)] = 1.0
    acc_g = np.linalg.inv(np.diag(model.gen_mass) - fa.d2[:n_h, :n_h] / b) @ sel  # ä per new state
    for m, name in enumerate(model.names):
        if f"qdot_{name}" in ss2.state_names:
            A[ss2.state_names.index(f"qdot_{name}")] += acc_g[m]
    on = ss2.output_names
    phi, _ = model.shapes(np.array([[model.x_cg_m, 0.0], [default_pilot_x_m(model), 0.0]]))
    for j, name in enumerate(("cg_accel_g", "pilot_accel_g")):
        C[on.index(name)] += phi[:, j] @ acc_g / G0_MPS2
    inertial = inertial_rows(model, t.load_names)
    for i, name in enumerate(t.load_names):
        C[on.index(name), n_x + 2 * (n_h + i)] += 1.0
        C[on.index(name)] += (fa.d2[n_h + i, :n_h] / b - inertial[i]) @ acc_g
    for j in range(n_c):
        name = f"hinge_moment_{t.controls[j]}_Nm"
        C[on.index(name), n_x + 2 * (n_h + n_l + j)] += 1.0
        C[on.index(name)] += (fa.d2[t.hinge_rows.start + j, :n_h] / b) @ acc_g
    fir = replace(ss2, a=A, b=B, c=C, d=D, zone_delays_s=taus,
                  state_names=(*ss2.state_names, *(f"gust_lpf_{i + 1}" for i in range(2 * n_g))))

    plant = plant_from_table(model, t, Actuators.of(sc.controls), b_ref_m=b, velocity_mps=u)
    om = np.linspace(0.05, w_top, 400)
    ref, _ = plant.responses(om)
    print(f"{n_taps} taps at {dlt * 1e3:.2f} ms, low-pass at {wc / 2 / math.pi:.1f} Hz, table top "
          f"{w_top / 2 / math.pi:.1f} Hz")
    for label, m in (("roger", ss), ("fir", fir)):
        rms, _, beyond = exact_spectrum_rms(replace(tm, continuous=m))
        frf = m.frequency_response(om)
        print(f"{label}: {m.a.shape[0]} states, {m.n_zones} gust taps")
        for i, name in enumerate(m.output_names):
            if name in psd.names and name in plant.names:
                j = plant.names.index(name)
                err = np.abs(frf[:, i] - ref[:, j]).max() / np.abs(ref[:, j]).max()
                print(f"  {name:26s} rms / psd {rms[i] / psd.rms(name):.4f}  beyond table {beyond[i]:.3f}  "
                      f"FRF error / peak {err:.4f}")


if __name__ == "__main__":
    main()
