"""The linear reference of the co-simulation: JSBSim's rigid airplane linearised at the cosim trim,
coupled with machgust's co-simulation block exactly as :func:`machgust.integrations.jsbsim.cosim.cosim` couples them.

Why: for the bundled Concorde JSBSim's own quasi-steady tables are the rigid airplane (CLα 4.35,
CMα −1.05, CMq + CMα̇ −25 per rad at M 2.0 against the Mach box's 2.03, −0.134, −0.33), so machgust's
standalone linear model (Mach-box rigid aerodynamics) is a different airplane. The reference for the
same airplane (issue 8: "JSBSim linearised at trim + machgust model") is built here:

1. :func:`linearise`: JSBSim's longitudinal rigid body at the round-Earth trim of
   :func:`machgust.integrations.jsbsim.fdm.trim`, ẋ = A x + B u, y = C x + D u, by central finite differences of
   JSBSim's own state derivatives. States x = (u, w [ft/s], q [rad/s], θ [rad], h [ft]) (body axes,
   relative to the Earth), inputs u = (``atmosphere/gust-down-fps``, the external reactions
   ``machgust_lift`` [lbf] and ``machgust_moment`` [lbf ft]), outputs y = (α, α̇ [rad, rad/s], Nz [g]).
   Each evaluation sets the state through JSBSim's initial condition and runs it with integration
   suspended and the trim status on (engines at their steady state, as in the trim), repeated until
   α̇ (which JSBSim takes from the previous frame's accelerations) is consistent with the
   accelerations, i.e. the implicit α̇ terms are solved; the state is read back from JSBSim and the
   Jacobian solved against the read-back perturbations. θ̇ is the attitude's rate relative to the
   local horizon, JSBSim's Euler rate (relative to the Earth-fixed axes) + V_north/R.
2. :class:`LinearFDM`: that model at the cosim dt (zero-order hold, exact for the linear model) behind
   the few property nodes the cosim loop touches, with JSBSim's frame timing: ``run()`` first
   integrates over dt with the inputs of the previous frame (JSBSim's Propagate integrates the
   derivatives computed in the previous frame), then evaluates α with the inputs just set and α̇ from
   the previous frame's derivatives (JSBSim's Auxiliary reads the previous frame's accelerations).
3. :func:`linear_reference`: :func:`machgust.integrations.jsbsim.cosim._elastic_loop` itself (the same block, the same
   inputs, the same quasi-steady subtraction and implicit ḧ/q̇ solve, the same compiled or Python
   loop body) on that linear airplane instead of JSBSim.

:func:`rigid_validation` compares the linear rigid model with plain JSBSim (no increments) on small
inputs of each kind.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.linalg import expm

from machgust.errors import ModelError
from machgust.timedomain._blas import single_blas_thread

STATES = ("u_fps", "w_fps", "q_radps", "theta_rad", "h_ft")
INPUTS = ("gust_down_fps", "lift_lbf", "moment_lbfft")
OUTPUTS = ("alpha_rad", "alphadot_radps", "nz_g")

_IC = ("ic/u-fps", "ic/w-fps", "ic/q-rad_sec", "ic/theta-rad", "ic/h-sl-ft")
_STATE_PROPS = ("velocities/u-fps", "velocities/w-fps", "velocities/q-rad_sec", "attitude/theta-rad",
                "position/h-sl-ft")
_INPUT_PROPS = ("atmosphere/gust-down-fps", "external_reactions/machgust_lift/magnitude",
                "external_reactions/machgust_moment/magnitude-lbsft")
_OUTPUT_PROPS = ("aero/alpha-rad", "aero/alphadot-rad_sec", "accelerations/Nz")
_STEP = np.array([1.0, 0.5, 2e-4, 2e-4, 20.0, 0.5, 2000.0, 2e5])
"""Central-difference steps: u, w [ft/s], q [rad/s], θ [rad], h [ft], gust [ft/s], lift [lbf], moment
[lbf ft] (small against the trim: V ≈ 1,935 ft/s, weight ≈ 3.1e5 lbf for the Concorde)."""


@dataclass(frozen=True)
class RigidLinearModel:
    """JSBSim's longitudinal rigid body linearised at trim (see the module docstring); perturbations
    from ``x0`` (trimmed states, :data:`STATES`) and ``y0`` (trimmed outputs, :data:`OUTPUTS`)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    x0: np.ndarray
    y0: np.ndarray
    alphadot_residual: float
    """max |α̇ − (u ẇ − w u̇)/(u² + w²)| (aero velocities) over the evaluations [rad/s]: the implicit α̇ solved."""

    def discrete(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Return (Φ, Γ) of x[k+1] = Φ x[k] + Γ u[k], the zero-order hold at ``dt_s``."""
        n_x, n_u = self.b.shape
        aug = np.zeros((n_x + n_u, n_x + n_u))
        aug[:n_x, :n_x] = self.a * dt_s
        aug[:n_x, n_x:] = self.b * dt_s
        e = expm(aug)
        return e[:n_x, :n_x], e[:n_x, n_x:]

    def short_period(self) -> complex:
        """Return the oscillatory eigenvalue with the larger frequency (upper half plane) [1/s]."""
        lam = np.linalg.eigvals(self.a)
        osc = lam[lam.imag > 0]
        if osc.size == 0:
            raise ModelError("linearised JSBSim: no oscillatory mode")
        return complex(osc[np.argmax(np.abs(osc))])


def linearise(fdm) -> RigidLinearModel:
    """Return JSBSim's longitudinal rigid body linearised at its current (trimmed) state.

    ``fdm`` must be trimmed (:func:`machgust.integrations.jsbsim.fdm.trim`); it is left at that trim (re-initialised
    from the same initial condition, inputs zero).
    """
    base = np.array([fdm[p] for p in _IC])

    def evaluate(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Return (read-back [x, u] (8,), [ẋ, y] (8,), α̇ consistency residual) at z = [x, u]."""
        for p, v in zip(_IC, z[:5], strict=True):
            fdm[p] = float(v)
        for p, v in zip(_INPUT_PROPS, z[5:], strict=True):
            fdm[p] = float(v)
        fdm.set_trim_status(True)
        try:
            prev = math.nan
            for _ in range(20):  # α̇ is the previous frame's: iterate to the consistent (implicit) solution
                fdm.run_ic()
                ad = fdm["aero/alphadot-rad_sec"]
                if ad == prev:
                    break
                prev = ad
            else:
                raise ModelError("linearised JSBSim: α̇ did not settle in 20 frames")
        finally:
            fdm.set_trim_status(False)
        got = np.array([fdm[p] for p in (*_STATE_PROPS, *_INPUT_PROPS)])
        theta_dot = fdm["velocities/thetadot-rad_sec"] + fdm["velocities/v-north-fps"] / fdm[
            "position/radius-to-vehicle-ft"]
        f = np.array([fdm["accelerations/udot-ft_sec2"], fdm["accelerations/wdot-ft_sec2"],
                      fdm["accelerations/qdot-rad_sec2"], theta_dot, fdm["velocities/h-dot-fps"],
                      *(fdm[p] for p in _OUTPUT_PROPS)])
        ua, wa = fdm["velocities/u-aero-fps"], fdm["velocities/w-aero-fps"]
        resid = abs(ad - (ua * f[1] - wa * f[0]) / (ua * ua + wa * wa))
        return got, f, resid

    z0 = np.r_[base, 0.0, 0.0, 0.0]
    dz, df, resid = np.empty((8, 8)), np.empty((8, 8)), 0.0
    for j in range(8):
        zp, zm = z0.copy(), z0.copy()
        zp[j] += _STEP[j]
        zm[j] -= _STEP[j]
        gp, fp, rp = evaluate(zp)
        gm, fm, rm = evaluate(zm)
        dz[:, j], df[:, j] = gp - gm, fp - fm
        resid = max(resid, rp, rm)
    x0, f0, r0 = evaluate(z0)
    if np.abs(f0[:5]).max() > 1e-6 or np.abs(x0[5:]).max() != 0.0:
        raise ModelError(f"linearised JSBSim: not at trim (derivatives {f0[:5]})")
    fdm.run_ic()  # trim status off, as the trim leaves it
    jac = df @ np.linalg.inv(dz)
    return RigidLinearModel(jac[:5, :5], jac[:5, 5:], jac[5:, :5], jac[5:, 5:], x0[:5], f0[5:], max(resid, r0))


class _Node:
    """A property node of :class:`LinearFDM` (``get_double_value``/``set_double_value``)."""

    __slots__ = ("value",)

    def __init__(self, value: float = 0.0):
        self.value = value

    def get_double_value(self) -> float:
        return self.value

    def set_double_value(self, v: float) -> None:
        self.value = v


class LinearFDM:
    """The linearised airplane at ``dt_s`` behind the property nodes the cosim loop uses (JSBSim's frame
    timing, see the module docstring). ``nodes`` maps JSBSim's property names to nodes."""

    def __init__(self, lin: RigidLinearModel, dt_s: float):
        self.lin = lin
        self.phi, self.gam = lin.discrete(dt_s)
        self.x = np.zeros(5)
        self.u_prev = np.zeros(3)
        self.inputs = [_Node() for _ in INPUTS]
        # The elevator stays at trim (the linearised airplane has no elevator input): the block reads 0.
        self.out = {p: _Node() for p in ("velocities/q-rad_sec", "attitude/theta-rad", "fcs/elevator-pos-rad",
                                         *_OUTPUT_PROPS)}
        self.nodes = dict(zip(_INPUT_PROPS, self.inputs, strict=True)) | self.out
        self._publish(np.zeros(5), np.zeros(3))
        self.out["aero/alphadot-rad_sec"].value = float(lin.y0[1])
        self.out["accelerations/Nz"].value = float(lin.y0[2])

    def _publish(self, x: np.ndarray, u: np.ndarray) -> None:
        lin, o = self.lin, self.out
        o["velocities/q-rad_sec"].value = float(lin.x0[2] + x[2])
        o["attitude/theta-rad"].value = float(lin.x0[3] + x[3])
        o["aero/alpha-rad"].value = float(lin.y0[0] + lin.c[0] @ x + lin.d[0] @ u)

    def run(self) -> None:
        """One frame: integrate with the previous frame's inputs, then evaluate with the current ones."""
        lin = self.lin
        lagged = lin.y0[1:] + lin.c[1:] @ self.x + lin.d[1:] @ self.u_prev  # the previous frame's α̇, Nz
        self.x = self.phi @ self.x + self.gam @ self.u_prev
        u = np.array([n.value for n in self.inputs])
        self._publish(self.x, u)
        self.out["aero/alphadot-rad_sec"].value = float(lagged[0])
        self.out["accelerations/Nz"].value = float(lagged[1])
        self.u_prev = u

    def __getitem__(self, prop: str) -> float:
        return self.nodes[prop].get_double_value()


def linearised_fdm(scenario, aircraft: str, dt_s: float) -> tuple[RigidLinearModel, float]:
    """Return (JSBSim's ``aircraft`` linearised at the cosim trim, the c.g. x [m] the gust delay uses)."""
    from machgust.integrations.jsbsim.cosim import prepare_fdm

    tmp = Path(tempfile.mkdtemp(prefix="machgust_cosim_linear_"))
    try:
        fdm, _, x_cg = prepare_fdm(scenario, aircraft, tmp, dt_s)
        return linearise(fdm), x_cg
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def linear_reference(scenario, aircraft: str = "Concorde", duration_s: float = 60.0, dt_s: float = 1.0 / 120.0,
                     seed: int = 0, discrete_gust_h_ft: float | None = None, lin: RigidLinearModel | None = None,
                     exchange: str = "auto"):
    """Return a :class:`~machgust.integrations.jsbsim.cosim.CosimResult` of the linear reference: :func:`cosim`'s
    loop (same block, gust, inputs and reactions) on JSBSim's ``aircraft`` linearised at trim
    (:func:`linearise`; ``lin`` reuses one). ``drift_*`` are the linear model's Δh [ft] and 0 (no Mach)."""
    from machgust.integrations.jsbsim.cosim import (
        CosimResult,
        _elastic_loop,
        _increment_block,
        cg_gust_down_fps,
        gust_record,
    )

    fl = scenario.flight
    n = int(round(duration_s / dt_s))
    with single_blas_thread():
        if lin is None:
            lin, x_cg = linearised_fdm(scenario, aircraft, dt_s)
        else:
            from machgust.integrations.jsbsim.cosim import _generated_x_cg

            x_cg = _generated_x_cg(scenario)
        block = _increment_block(scenario, dt_s)
        w = gust_record(scenario, n, dt_s, seed, discrete_gust_h_ft)
        fdm = LinearFDM(lin, dt_s)
        y, u, how, _ = _elastic_loop(block, fdm.nodes, fdm.run, w, cg_gust_down_fps(w, x_cg, fl.velocity_mps, dt_s),
                                  n, dt_s, exchange)
    model = block.stepper.model
    alpha0 = math.degrees(lin.y0[0])
    return CosimResult(f"{aircraft} (linearised)", alpha0, math.nan, math.nan, n, dt_s, block.wall_s,
                       float(fdm.x[4]), 0.0, np.arange(n) * dt_s, w, model.output_names, model.output_units, y, u,
                       model, how)


def rigid_validation(scenario, aircraft: str, dt_s: float, inputs: np.ndarray,
                     lin: RigidLinearModel | None = None) -> dict:
    """Run plain JSBSim (rigid, no increments) and :class:`LinearFDM` on the same input records
    ``inputs`` (n, 3) (:data:`INPUTS` order, perturbations) from the trim; return {signal: (JSBSim
    record, linear record)} for q, θ, α [rad, perturbations] and Nz [g, perturbation]."""
    from machgust.integrations.jsbsim.cosim import prepare_fdm

    inputs = np.asarray(inputs, float)
    n = inputs.shape[0]
    props = ("velocities/q-rad_sec", "attitude/theta-rad", "aero/alpha-rad", "accelerations/Nz")
    tmp = Path(tempfile.mkdtemp(prefix="machgust_cosim_linear_"))
    try:
        with single_blas_thread():
            fdm, _, _ = prepare_fdm(scenario, aircraft, tmp, dt_s)
            if lin is None:
                lin = linearise(fdm)
            lf = LinearFDM(lin, dt_s)
            got = {p: np.empty((n, 2)) for p in props}
            ref = {p: (fdm[p], lf[p]) for p in props}
            for i in range(n):
                for k, p in enumerate(_INPUT_PROPS):
                    fdm[p] = float(inputs[i, k])
                    lf.nodes[p].set_double_value(float(inputs[i, k]))
                fdm.run()
                lf.run()
                for p in props:
                    got[p][i] = (fdm[p] - ref[p][0], lf[p] - ref[p][1])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {p.split("/")[1]: (g[:, 0], g[:, 1]) for p, g in got.items()}
