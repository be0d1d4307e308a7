"""JSBSim co-simulation: the nonlinear rigid airplane in JSBSim, machgust's increments in the loop.

Decomposition (nothing is counted twice):

- JSBSim integrates the rigid 6-DOF body, the atmosphere, propulsion and its own rigid
  quasi-steady aerodynamics (CL, CM with CMq and CMα̇, drag polar), including its response to the
  uniform gust ``atmosphere/gust-down-fps`` through α at the c.g.
- machgust adds only what that lacks — elastic modes and unsteady (lag) aerodynamics with gust
  penetration — as ΔL, ΔM through the external reactions ``machgust_lift``/``machgust_moment``:
  the block's whole unsteady + elastic force on the rigid modes MINUS machgust's own rigid
  quasi-steady part, qS[CLα Δα + (CLq Δq + CLα̇ α̇)c/2U] and CM likewise, with the Mach-box
  derivatives of the scenario about its structural c.g. (:func:`machgust.integrations.jsbsim.aircraft.rigid_aero`),
  evaluated on JSBSim's own α, q and α̇ of the step (Δ: from trim; α includes the gust at the c.g.).
- The same frozen gust field drives both, in the scenario's coordinates: machgust's zones see
  w(t − x_z/U) (w at x = 0); JSBSim sees the value at the structural c.g., w(t − x_cg/U), with the
  sign flipped (machgust's w is positive up, JSBSim's gust is positive down in NED).

The two aircraft differ only in what JSBSim's quasi-steady part is:

- **generated** (:mod:`machgust.integrations.jsbsim.aircraft`): its XML carries exactly those Mach-box derivatives,
  so JSBSim's quasi-steady lift and moment are the ones subtracted, and JSBSim + ΔL is the block's
  total: the linear model's airplane.
- **Concorde** (bundled, GPL; transformed at run time in a temporary folder): JSBSim applies its own
  tables. ΔL is still block total − Mach-box quasi-steady, i.e. only the unsteady and elastic
  increment over a quasi-steady rigid airplane; JSBSim's tables take the Mach box's place for the
  quasi-steady rigid part, so nothing counts twice, but the rigid airplane is JSBSim's: at M 2.0 /
  55,000 ft its CLα 4.35, CMα −1.05 (about its c.g.), CMq + CMα̇ −25 per rad against the Mach box's
  2.03, −0.134, −0.33 (c = 27.66 m both). That difference is the approximation. Reference points and
  inertia are aligned to the scenario's structural model: JSBSim's c.g. (33.3 m from its nose) stands
  for the structural c.g. (42.6 m from the scenario's nose; the gust delay uses the latter, ΔL acts at
  JSBSim's c.g., ΔM is about it); its fuel is set so that its mass is the structural 140 t (full
  tanks: 185 t) and its empty I_yy shifted in the copy so that its total I_yy is the structural
  1.89e7 kg m² (as loaded: 3.12e7), so the same ΔL, ΔM give JSBSim the rigid accelerations the block
  assumes. Its linear reference is therefore not machgust's standalone linear model (Mach-box rigid
  aerodynamics: 1−cos H = 350 ft pivot bending +8.6 %, c.g. −6.6 % against it) but JSBSim's Concorde
  linearised at this trim with the same block in the same loop (:mod:`machgust.integrations.jsbsim.linear`): peaks
  within 0.2 %, turbulence rms within 0.1 %.

With ``elastic=False`` the external reactions stay exactly zero and the run equals plain JSBSim bit
for bit (same dt, same gust).

Trim (:func:`trim`): JSBSim's own full trim, then a Newton iteration on the round-Earth equilibrium
(q₀ = −V/R, so that the attitude follows the local horizon; :func:`_round_earth_trim`). The block's
rigid inputs are relative to that equilibrium (θ − θ₀, q − q₀).

The exchange is implicit in the rigid accelerations (:class:`_Exchange`): the block's ḧ and q̇
inputs are solved, in the same step, from its own lift and moment on the rigid modes
(m ḧ = L, I_yy q̇ = M with the structural model's m and I_yy, a 2 × 2 solve through the block's
feed-through), while θ, ḣ and q come from JSBSim's state. For the Concorde, whose JSBSim lift differs
from the block's by the quasi-steady difference, this keeps the block's loads self-consistent (its
inertial relief balances its own aerodynamic forces, as in the linear model) rather than following
JSBSim's acceleration. The explicit exchange it replaces (ḧ by differencing JSBSim's ḣ, JSBSim's q̇ of
the previous step) put turbulence pivot bending 37 % above the linear model because the inertial
relief nearly cancels the aerodynamic bending; measured now within 2 %.

Speed: the loop body runs in a small CPython extension (``cosim_step.c``, built with gcc on
first use, :mod:`machgust.integrations.jsbsim._native`): four property reads, one call, three property writes and
``run()`` per step; without a compiler the same arithmetic runs in Python. The run (and the JSBSim-
alone peer :func:`plain_jsbsim_steps_per_s`) holds OpenBLAS to one thread
(:func:`machgust.timedomain._blas.single_blas_thread`).

The machgust block is :func:`machgust.timedomain.statespace.assemble_cosim`: the free model's fitted
aerodynamics with the rigid plunge and pitch as inputs from JSBSim and the flexible modes and lag
states as its own states.
"""

from __future__ import annotations

import logging
import math
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from machgust.errors import InputError, ModelError
from machgust.gust.section import scenario_turbulence
from machgust.integrations.jsbsim.aircraft import LBF, RigidAero
from machgust.integrations.jsbsim.fdm import load_fdm, trim
from machgust.scenario.schema import FT
from machgust.timedomain._blas import single_blas_thread

if TYPE_CHECKING:
    import jsbsim

    from machgust.gla.controller import Controller
    from machgust.timedomain._native import CompiledStepper
    from machgust.timedomain.discrete import DiscreteModel, Stepper

log = logging.getLogger(__name__)

@dataclass(frozen=True)
class CosimResult:
    """A co-simulation run: trim, timing, drift and the recorded outputs (t (n,), y (n, n_y))."""

    aircraft: str
    alpha_deg: float
    throttle: float
    elevator_deg: float
    steps: int
    dt_s: float
    wall_s: float
    drift_altitude_ft: float
    drift_mach: float
    t: np.ndarray
    w_mps: np.ndarray
    names: tuple[str, ...]
    units: tuple[str, ...]
    y: np.ndarray
    u: np.ndarray | None = None
    """The block's inputs as fed, float (n, n_in) in ``model.input_names`` order (elastic runs)."""
    model: DiscreteModel | None = None
    """The block's :class:`~machgust.timedomain.discrete.DiscreteModel` (None for a rigid run)."""
    exchange: str = "rigid"
    """How the loop body ran: ``c-extension``, ``python-ctypes``, ``python-numpy`` or ``rigid``."""
    elevator_rad: np.ndarray | None = None
    """JSBSim's elevator position relative to trim each step, as the block read it [rad] (n,)."""
    elevator_control: str | None = None
    """The block's control that follows JSBSim's elevator (None: the block has none)."""


def gust_record(scenario, n: int, dt_s: float, seed: int, discrete_gust_h_ft: float | None) -> np.ndarray:
    """Return the frozen gust at x = 0, w [m/s] positive up (n,): a 1−cos gust or Dryden turbulence."""
    from machgust.gust.discrete import design_gust_velocity, one_minus_cosine

    u = scenario.flight.velocity_mps
    t = np.arange(n) * dt_s
    if discrete_gust_h_ft is not None:
        h = discrete_gust_h_ft * FT
        return one_minus_cosine(t, h, design_gust_velocity(scenario.flight.altitude_m, 1.0, h), u)
    from machgust.gust.turbulence import generate_turbulence, turbulence_filter

    turb = scenario_turbulence(scenario)
    kind = "von_karman" if turb.spectrum == "von_karman" else "dryden"
    filt = turbulence_filter(kind, turb.sigma_w_mps, turb.scale_m, u)
    return generate_turbulence(filt, dt_s, n, np.random.default_rng(seed))


def cosim(scenario, aircraft: str = "generated", duration_s: float = 60.0, dt_s: float = 1.0 / 120.0,
          seed: int = 0, discrete_gust_h_ft: float | None = None, elastic: bool = True,
          gust: bool = True, exchange: str = "auto", controller: Controller | None = None,
          elevator_cmd_norm: np.ndarray | None = None) -> CosimResult:
    """Return a co-simulation run of ``scenario`` in JSBSim's ``aircraft`` (see the module docstring).

    ``exchange``: ``"auto"`` (the compiled loop body when it builds, else Python) or ``"python"``
    (the Python loop body; the same bits as the compiled one when the ctypes stepper is there).
    ``controller``: a law (:mod:`machgust.gla.controller`) in the block's loop, sampled at its step (which
    must be ``dt_s``): its commands add to the block's command inputs. ``elevator_cmd_norm``: a pilot
    input, JSBSim's normalised pitch command added to the trim's each step (n,), which moves JSBSim's
    elevator and through it the block's (:func:`~machgust.integrations.jsbsim.aircraft.elevator_control`).
    """
    if exchange not in ("auto", "python"):
        raise InputError(f"exchange: {exchange!r} is not 'auto' or 'python'")
    with single_blas_thread():
        return _cosim(scenario, aircraft, duration_s, dt_s, seed, discrete_gust_h_ft, elastic, gust, exchange,
                      controller, elevator_cmd_norm)


def _cosim(scenario, aircraft: str, duration_s: float, dt_s: float, seed: int, discrete_gust_h_ft: float | None,
           elastic: bool, gust: bool, exchange: str, controller: Controller | None = None,
           elevator_cmd_norm: np.ndarray | None = None) -> CosimResult:
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise InputError(f"--duration-s: {duration_s} must be > 0")
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise InputError(f"--dt-s: {dt_s} must be > 0")
    if elastic and scenario.structure is None:
        raise ModelError(f"cosim: elastic increments for {aircraft} need the scenario's machgust model; "
                         f"{scenario.source} has no [structure] (run with --rigid for plain JSBSim)")
    if controller is not None and not elastic:
        raise InputError("--controller: the law runs in the block's loop; not with --rigid")
    if controller is not None and abs(controller.dt_s - dt_s) > 1e-12 * dt_s:
        raise InputError(f"--dt-s: {dt_s:g} s; a --controller run steps at the controller's {controller.dt_s:g} s")
    fl = scenario.flight
    n = int(round(duration_s / dt_s))
    if elevator_cmd_norm is not None:
        elevator_cmd_norm = np.asarray(elevator_cmd_norm, float)
        if elevator_cmd_norm.shape != (n,) or not np.all(np.isfinite(elevator_cmd_norm)):
            raise InputError(f"elevator_cmd_norm: {n} finite values expected (one per step)")
    block = _increment_block(scenario, dt_s, controller) if elastic else None
    tmp = Path(tempfile.mkdtemp(prefix="machgust_cosim_"))
    try:
        fdm, (alpha, throttle, elev), x_cg = prepare_fdm(scenario, aircraft, tmp, dt_s)
        w = gust_record(scenario, n, dt_s, seed, discrete_gust_h_ft) if gust else np.zeros(n)
        gust_down_fps = cg_gust_down_fps(w, x_cg, fl.velocity_mps, dt_s)
        nodes = _property_nodes(fdm, aircraft, (
            "atmosphere/gust-down-fps", "external_reactions/machgust_lift/magnitude",
            "external_reactions/machgust_moment/magnitude-lbsft", "position/h-sl-ft", "velocities/mach",
            "accelerations/Nz", "fcs/elevator-cmd-norm", *_SIGNALS))
        g_node = nodes["atmosphere/gust-down-fps"]
        nz, h_node, m_node = nodes["accelerations/Nz"], nodes["position/h-sl-ft"], nodes["velocities/mach"]
        h0, m0, nz0 = h_node.get_double_value(), m_node.get_double_value(), nz.get_double_value()
        run = fdm.run
        names: tuple[str, ...]
        units: tuple[str, ...]
        if elevator_cmd_norm is not None:  # the pilot's input on top of the trim's command
            pilot = iter((nodes["fcs/elevator-cmd-norm"].get_double_value() + elevator_cmd_norm).tolist())
            set_cmd = nodes["fcs/elevator-cmd-norm"].set_double_value

            def run() -> None:  # type: ignore[misc]  # JSBSim's step with this step's pilot command
                set_cmd(next(pilot))
                fdm.run()
        if block is None:
            y = np.empty((n, 1))
            t0 = time.perf_counter()
            for i in range(n):
                g_node.set_double_value(float(gust_down_fps[i]))
                run()
                y[i, 0] = nz.get_double_value() - nz0
            wall = time.perf_counter() - t0
            names, units = ("cg_accel_g",), ("g",)
        else:
            y, u, how, elev_rad = _elastic_loop(block, nodes, run, w, gust_down_fps, n, dt_s, exchange)
            wall = block.wall_s
            names, units = block.stepper.model.output_names, block.stepper.model.output_units
        dh, dm = h_node.get_double_value() - h0, m_node.get_double_value() - m0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if block is None:
        return CosimResult(aircraft, alpha, throttle, elev, n, dt_s, wall, dh, dm, np.arange(n) * dt_s, w,
                           tuple(names), tuple(units), y)
    return CosimResult(aircraft, alpha, throttle, elev, n, dt_s, wall, dh, dm, np.arange(n) * dt_s, w,
                       tuple(names), tuple(units), y, u, block.stepper.model, how, elev_rad, block.elevator)


def _property_nodes(fdm: jsbsim.FGFDMExec, aircraft: str, props: tuple[str, ...]) -> dict[str, jsbsim.FGPropertyNode]:
    """Return JSBSim's property nodes ``props`` (the loop reads and sets them without a lookup by name)."""
    pm = fdm.get_property_manager()
    nodes = {}
    for p in props:
        node = pm.get_node(p, False)
        if node is None:
            raise ModelError(f"cosim: JSBSim's {aircraft} has no property {p!r}")
        nodes[p] = node
    return nodes


def prepare_fdm(scenario, aircraft: str, tmp: Path,
                dt_s: float) -> tuple[jsbsim.FGFDMExec, tuple[float, float, float], float]:
    """Return (JSBSim loaded from ``tmp`` and trimmed at the scenario's flight condition, (α [deg],
    throttle, elevator [deg]), the c.g. x [m] in the scenario's coordinates that the gust delay uses).

    The bundled Concorde's increment lift is moved to JSBSim's c.g. (the block's lift acts at its own).
    """
    fl = scenario.flight
    fdm = load_fdm(scenario, aircraft, tmp, dt_s)
    trimmed = trim(fdm, fl.mach, fl.altitude_m / FT)
    # JSBSim's uniform gust is the field at the c.g. (machgust's zones carry the penetration). The
    # field is frozen in the scenario's coordinates (x aft from its nose), so the c.g. is the
    # structural model's, which JSBSim's c.g. stands for (the bundled Concorde's own c.g. is 33.3 m
    # from its nose, the scenario's 42.6 m: its planform sits further aft on the same chord).
    if scenario.structure is not None:
        x_cg = _generated_x_cg(scenario)
    else:
        x_cg = fdm["inertia/cg-x-in"] * 0.0254
    if aircraft == "Concorde":  # the increment lift acts at JSBSim's c.g., as the block's at its own
        for c in "xyz":
            fdm[f"external_reactions/machgust_lift/location-{c}-in"] = fdm[f"inertia/cg-{c}-in"]
    return fdm, trimmed, x_cg


def cg_gust_down_fps(w: np.ndarray, x_cg_m: float, velocity_mps: float, dt_s: float) -> np.ndarray:
    """Return JSBSim's ``atmosphere/gust-down-fps`` record (NED, positive down) for the gust ``w`` at
    x = 0 (positive up): the frozen field at the c.g., w(t − x_cg/U), linearly interpolated."""
    n = len(w)
    delay = max(x_cg_m, 0.0) / velocity_mps / dt_s
    w_cg = np.interp(np.arange(n) - delay, np.arange(n), w, left=0.0)
    return -w_cg / FT


@dataclass
class _Block:
    """machgust's side of the loop: the discrete co-simulation block and JSBSim's quasi-steady part."""

    stepper: Stepper | CompiledStepper
    aero: RigidAero
    q_pa: float
    area_m2: float
    chord_m: float
    velocity_mps: float
    mass_kg: float
    iyy_kgm2: float
    elevator: str | None = None
    """The control whose command follows JSBSim's elevator (None: none)."""
    elevator_input: int = -1
    """Its command's index among the block's inputs after the rigid motion (−1: none)."""
    n_commands: int = 0
    wall_s: float = 0.0


def _increment_block(scenario, dt_s: float, controller: Controller | None = None) -> _Block:
    """Return the co-simulation block (:func:`machgust.timedomain.statespace.assemble_cosim`) at ``dt_s``,
    with the scenario's control surfaces (command inputs after the rigid motion) and ``controller``'s law
    closed around it (:func:`machgust.gla.loop.closed_loop_discrete`, its commands added to the inputs')."""
    from machgust.integrations.jsbsim.aircraft import elevator_control, rigid_aero
    from machgust.structure.modes import scenario_modal_model
    from machgust.timedomain._native import compiled_stepper
    from machgust.timedomain.discrete import Stepper
    from machgust.timedomain.model import build_time_model
    from machgust.timedomain.statespace import COSIM_INPUTS, COSIM_UNITS, assemble_cosim, discretize

    fl, ref = scenario.flight, scenario.reference
    tm = build_time_model(scenario, dt_s=dt_s)
    model = scenario_modal_model(scenario)
    assert tm.continuous.aero is not None  # build_time_model keeps its fitted aerodynamics
    blk = assemble_cosim(model, tm.continuous.table, tm.continuous.aero, b_ref_m=ref.b_ref_m,
                         velocity_mps=fl.velocity_mps, controls=scenario.controls)
    cmds = tuple((f"delta_{c.name}_cmd_rad", "rad") for c in scenario.controls)
    d = discretize(blk, dt_s, other_inputs=tuple(zip(COSIM_INPUTS, COSIM_UNITS, strict=True)) + cmds)
    if controller is not None:
        from machgust.gla.loop import closed_loop_discrete

        d = closed_loop_discrete(d, controller, external_commands=True)
    stepper = compiled_stepper(d) or Stepper(d)  # the C step when gcc is there (same arithmetic)
    elev = elevator_control(scenario)
    je = [c.name for c in scenario.controls].index(elev) if elev is not None else -1
    # The rigid modes' generalized masses: plunge a = h (unit translation), pitch a = b·θ.
    return _Block(stepper, rigid_aero(scenario, model.x_cg_m, model.mass_kg), fl.dynamic_pressure_pa, ref.area_m2,
                  ref.chord_m, fl.velocity_mps, float(model.gen_mass[0]),
                  float(model.gen_mass[1]) * ref.b_ref_m**2, elev, je, len(cmds))



_SIGNALS = ("velocities/q-rad_sec", "attitude/theta-rad", "aero/alpha-rad", "aero/alphadot-rad_sec",
            "fcs/elevator-pos-rad")
"""JSBSim's rigid-body signals the exchange reads each step, in the order it takes them."""


def _elastic_loop(block: _Block, nodes, run, w, gust_down_fps, n: int, dt_s: float,
                  exchange: str = "auto") -> tuple[np.ndarray, np.ndarray, str, np.ndarray]:
    """Run JSBSim with machgust's increments (see the module docstring for the decomposition).

    Each step, before JSBSim advances: the block takes the gust at x = 0 and JSBSim's rigid motion
    relative to trim (θ − θ₀, the air-relative ḣ = U(θ − α) likewise, q − q₀) and the rigid
    accelerations ḧ, q̇ that its own lift and moment on the rigid modes give in the same step
    (implicit exchange, :class:`_Exchange`), and returns the whole unsteady aerodynamic lift and
    pitching moment on the rigid modes (rigid, elastic and gust parts with penetration). JSBSim
    already applies its own quasi-steady rigid part, for the generated aircraft
    qS[CLα Δα + (CLq Δq + CLα̇ α̇)c/2U] (and CM likewise) with Δα including the gust at the c.g.;
    the external reactions get the block's total minus machgust's own
    quasi-steady part (the same derivatives for the generated aircraft; for the Concorde JSBSim's tables
    stand in for them, see the module docstring), so nothing counts twice.

    JSBSim's elevator position relative to trim is the command of the block's elevator control (if it
    has one, :func:`~machgust.integrations.jsbsim.aircraft.elevator_control`; its other commands are 0
    unless a law is closed around the block), and the quasi-steady part subtracted includes
    qS·CLδe·Δδe (CM likewise), JSBSim's own elevator term for the generated aircraft.

    Returns (outputs (n, n_y), block inputs (n, n_in), how the loop body ran, JSBSim's elevator relative
    to trim (n,) [rad]). The loop body is the
    compiled extension (:mod:`machgust.integrations.jsbsim._native`) when it builds and ``exchange`` is
    ``"auto"``, else Python; both do the same operations in the same order.
    """
    from machgust.timedomain._native import CompiledStepper

    g_node = nodes["atmosphere/gust-down-fps"]
    lift = nodes["external_reactions/machgust_lift/magnitude"]
    moment = nodes["external_reactions/machgust_moment/magnitude-lbsft"]
    model = block.stepper.model
    out = np.empty((n, len(model.output_names)))
    inp = np.empty((n, len(model.input_names)))
    x = _Exchange(block, model, nodes["attitude/theta-rad"].get_double_value(),
                  nodes["aero/alpha-rad"].get_double_value(), nodes["fcs/elevator-pos-rad"].get_double_value())
    elev = np.empty(n)
    gdl = np.ascontiguousarray(gust_down_fps, float)
    ext = _cosim_ext() if exchange == "auto" else None
    set_l, set_m, set_g = lift.set_double_value, moment.set_double_value, g_node.set_double_value
    gq, gth, ga, gad, gel = (nodes[p].get_double_value for p in _SIGNALS)
    # The trimmed pitch rate over the round Earth, q₀ = −V/R (see trim()): the attitude following the
    # local horizon. The block's rigid pitch is relative to that equilibrium, so it takes q − q₀ (its
    # θ − θ₀ is the derivative's integral then), and the quasi-steady part subtracted from its lift is
    # evaluated on q − q₀ too: JSBSim's own CLq·q₀, CMq·q₀ are part of its trim, both zero at trim.
    q0 = gq()
    if ext is not None:
        keep = x.native_buffers(model, np.ascontiguousarray(w, float), gdl, inp, out, elev, n)
        state, step = ext.new(*keep[0]), ext.step
        t0 = time.perf_counter()
        for gd in gdl.tolist():
            lf, mm = step(state, gq() - q0, gth(), ga(), gad(), gel())
            set_l(lf)
            set_m(mm)
            set_g(gd)
            run()
        block.wall_s = time.perf_counter() - t0
        if ext.count(state) != n:
            raise ModelError(f"cosim: the compiled loop took {ext.count(state)} of {n} steps")
        del keep
        return out, inp, "c-extension", elev
    stepper = block.stepper
    how = "python-ctypes" if isinstance(stepper, CompiledStepper) else "python-numpy"
    wl, gdl_l = np.asarray(w, float).tolist(), gdl.tolist()
    t0 = time.perf_counter()
    for i in range(n):
        qv, alpha, de = gq() - q0, ga(), gel() - x.de0
        v = x.inputs(wl[i], qv, gth(), alpha, de, stepper.state)
        inp[i] = v
        elev[i] = de
        y = stepper.step(v)
        out[i] = y
        lf, mm = x.reactions(y, alpha, gad(), qv, de, gdl_l[i])
        set_l(lf)
        set_m(mm)
        set_g(gdl_l[i])
        run()
    block.wall_s = time.perf_counter() - t0
    return out, inp, how, elev


class _Exchange:
    """The per-step arithmetic between JSBSim and the block (Python reference of ``cosim_step.c``).

    Implicit in the rigid accelerations: the block's lift and moment on the rigid modes are
    y_0,1 = r_0,1 + D_0,1;ḧ ḧ + D_0,1;q̇ q̇ (r: everything else, this step's state and inputs) and the
    rigid body's m ḧ = y_0, I_yy q̇ = y_1 (perturbations from trim, where they balance), so
    [ḧ, q̇] = K⁻¹ r with K = [[m − D_0ḧ, −D_0q̇], [−D_1ḧ, I_yy − D_1q̇]], solved in the same step.
    Measured: the explicit exchange (ḧ by differencing JSBSim's ḣ, JSBSim's q̇ of the previous step)
    put turbulence pivot bending 37 % above the linear model; the implicit one is within 2 %.
    """

    def __init__(self, block: _Block, model, th0: float, a0: float, de0: float):
        a = block.aero
        self.th0, self.a0, self.de0, self.u_inf = th0, a0, de0, block.velocity_mps
        self.je, self.n_cmd = block.elevator_input, block.n_commands
        self.cl_de, self.cm_de = (a.cl_de, a.cm_de) if block.elevator is not None else (0.0, 0.0)
        self.qs = block.q_pa * block.area_m2
        self.qsc = block.q_pa * block.area_m2 * block.chord_m
        self.c2u = block.chord_m / (2.0 * block.velocity_mps)
        self.coef = (a.cl_alpha, a.cl_q, a.cl_alphadot, a.cm_alpha, a.cm_q, a.cm_alphadot)
        self.lbf, self.lbf_ft = LBF, LBF * FT
        self.g_prev = 0.0  # the gust JSBSim's current state has seen (set before the last run())
        nz = model.n_zones
        jh, jq = nz + 3, nz + 4  # ḧ, q̇ in the full input vector [zones, θ, ḣ, q, ḧ, q̇]
        d = model.d
        k00, k01 = block.mass_kg - float(d[0, jh]), -float(d[0, jq])
        k10, k11 = -float(d[1, jh]), block.iyy_kgm2 - float(d[1, jq])
        det = k00 * k11 - k01 * k10
        self.kinv = (k11 / det, -k01 / det, -k10 / det, k00 / det)
        self.rows = [(model.c[k].tolist(), model.d[k].tolist()) for k in (0, 1)]
        dd = np.floor(model.zone_delay_samples).astype(int)
        self.i0 = (model.history - 1 - dd).tolist()
        self.f = (model.zone_delay_samples - dd).tolist()
        self.hist = [0.0] * model.history

    def inputs(self, w: float, qv: float, theta: float, alpha: float, de: float, state) -> list:
        """Return the block inputs [w, Δθ, ḣ, q, ḧ, q̇, commands] from JSBSim's state before its step
        (``de``: its elevator relative to trim, the elevator control's command) and the block's state
        ``state`` (ḧ, q̇ implicit, see the class docstring)."""
        dth = theta - self.th0
        # The plunge rate relative to the air, from JSBSim's α with the gust at the c.g. taken out
        # (machgust's zones carry the gust): ḣ = U(θ − α). JSBSim's ḣ over the round Earth would
        # add the V²t/R climb of its q = 0 trim, which is no motion through the air.
        alpha_rb = alpha - self.a0 + self.g_prev * FT / self.u_inf
        hd = self.u_inf * (dth - alpha_rb)
        h = self.hist
        del h[0]
        h.append(w)
        u = [(1.0 - f) * h[i] + f * h[i - 1] for i, f in zip(self.i0, self.f, strict=True)]
        cmd = [0.0] * self.n_cmd
        if self.je >= 0:
            cmd[self.je] = de
        u += [dth, hd, qv, 0.0, 0.0, *cmd]
        r, xs = [], state.tolist()
        for c_row, d_row in self.rows:  # y_k with ḧ = q̇ = 0, summed in the compiled step's order
            acc = 0.0
            for cv, xv in zip(c_row, xs, strict=True):
                acc += cv * xv
            for dv, uv in zip(d_row, u, strict=True):
                acc += dv * uv
            r.append(acc)
        k00, k01, k10, k11 = self.kinv
        hdd = k00 * r[0] + k01 * r[1]
        qdot = k10 * r[0] + k11 * r[1]
        return [w, dth, hd, qv, hdd, qdot, *cmd]

    def reactions(self, y, alpha: float, alphadot: float, qv: float, de: float,
                  gust_down_fps: float) -> tuple[float, float]:
        """Return the external reactions (lift [lbf], moment [lbf ft]): the block's unsteady lift and
        moment on the rigid modes (y[0], y[1]) minus machgust's quasi-steady rigid part (Mach box; for
        the generated aircraft that is JSBSim's own), its elevator term on ``de`` included."""
        cla, clq, clad, cma, cmq, cmad = self.coef
        dal = alpha - self.a0
        l_qs = self.qs * (cla * dal + (clq * qv + clad * alphadot) * self.c2u + self.cl_de * de)
        m_qs = self.qsc * (cma * dal + (cmq * qv + cmad * alphadot) * self.c2u + self.cm_de * de)
        self.g_prev = gust_down_fps
        return (float(y[0]) - l_qs) / self.lbf, (float(y[1]) - m_qs) / self.lbf_ft

    def native_buffers(self, model, w, gdown, inp, out, elev, n: int) -> tuple:
        """Return ((dims, addresses, constants), *arrays): the arguments of ``_cosim_step.new`` and
        the arrays behind its addresses (keep them alive while the state is in use)."""
        blk = _block_arrays(model)
        hist, xs = np.zeros(model.history), np.zeros(model.n_states)
        y, u, work = np.zeros(model.c.shape[0]), np.zeros(model.b.shape[1]), np.zeros(model.n_states)
        arrays = (*blk, hist, xs, y, u, work, w, gdown, inp, out, elev)
        for arr in arrays:
            assert arr.flags.c_contiguous and arr.dtype.itemsize == 8
        n_in = len(model.input_names)
        assert inp.shape == (n, n_in) and out.shape == (n, y.size) and w.size >= n and gdown.size >= n
        assert elev.shape == (n,) and n_in == 6 + self.n_cmd
        dims = (model.n_states, model.n_zones, n_in - 1, y.size, model.history, n, self.je)
        consts = (self.th0, self.a0, self.u_inf, FT, self.qs, self.qsc, self.c2u, *self.coef, self.lbf,
                  self.lbf_ft, *self.kinv, self.de0, self.cl_de, self.cm_de)
        return ((dims, tuple(a.ctypes.data for a in arrays), consts), *arrays)


def _column_plan(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (idx, val) of ``cosim_step.c``'s column plan of ``m``: columns with at most half
    their entries nonzero are stepped by their nonzeros only (no bit changes, see the C source)."""
    rows, cols = m.shape
    nz = m != 0.0
    dense = nz.sum(axis=0) * 2 > rows
    keep = nz & ~dense[None, :]
    ptr = np.r_[0, np.cumsum(keep.sum(axis=0))]
    col, row = np.nonzero(keep.T)  # column by column, rows ascending within a column
    idx = np.concatenate([dense.astype(np.int64), ptr.astype(np.int64), row.astype(np.int64)])
    return np.ascontiguousarray(idx, np.int64), np.ascontiguousarray(m[row, col], float)


def _block_arrays(model) -> tuple[np.ndarray, ...]:
    """Return A, B, C, D transposed, their column plans (idx A..D, val A..D), the zone delay
    indices and fractions, as the compiled step takes them."""
    mats = (model.a, model.b, model.c, model.d)
    tr = [np.ascontiguousarray(m.T, float) for m in mats]
    plans = [_column_plan(np.asarray(m, float)) for m in mats]
    d = np.floor(model.zone_delay_samples).astype(int)
    i0 = np.ascontiguousarray(model.history - 1 - d, dtype=np.int64)
    f = np.ascontiguousarray(model.zone_delay_samples - d, float)
    return (*tr, *(p[0] for p in plans), *(p[1] for p in plans), i0, f)


def replay_block(model, u: np.ndarray, exchange: str) -> np.ndarray:
    """Return the block's outputs (n, n_y) stepped from rest on recorded inputs ``u`` (n, n_in) with
    the arithmetic of the loop body ``exchange`` (:attr:`CosimResult.exchange`) — the replay of a
    co-simulation log on its logged JSBSim inputs.

    Raises
    ------
    ModelError
        If that loop body cannot run here (no compiler): the bits would not be comparable.
    """
    from machgust.timedomain._native import compiled_stepper
    from machgust.timedomain.discrete import Stepper

    u = np.ascontiguousarray(u, float)
    n = u.shape[0]
    if u.shape != (n, len(model.input_names)):
        raise InputError(f"replay_block: u {u.shape} does not match the inputs {model.input_names}")
    y = np.empty((n, len(model.output_names)))
    if exchange == "c-extension":
        ext = _cosim_ext()
        if ext is None:
            raise ModelError("replay: the log was stepped by the compiled exchange, which does not build here")
        arrays = (*_block_arrays(model), u, y)
        dims = (model.n_states, model.n_zones, len(model.input_names) - 1, y.shape[1], model.history, n)
        ext.run(dims, tuple(a.ctypes.data for a in arrays))
        return y
    stepper: Stepper | CompiledStepper | None
    if exchange == "python-ctypes":
        stepper = compiled_stepper(model)
        if stepper is None:
            raise ModelError("replay: the log was stepped by the compiled stepper, which does not build here")
    elif exchange == "python-numpy":
        stepper = Stepper(model)
    else:
        raise InputError(f"replay_block: no block in a {exchange!r} run")
    for i in range(n):
        y[i] = stepper.step(u[i])
    return y


def _cosim_ext():
    from machgust.integrations.jsbsim._native import load

    return load()


def _generated_x_cg(scenario) -> float:
    from machgust.structure.modes import scenario_modal_model

    return scenario_modal_model(scenario).x_cg_m


def plain_jsbsim_steps_per_s(scenario, aircraft: str, dt_s: float, steps: int = 20000) -> float:
    """Return JSBSim-alone steps/s for ``aircraft`` at ``dt_s`` after trim (the performance peer), under
    the same :func:`machgust.timedomain._blas.single_blas_thread` as :func:`cosim`."""
    tmp = Path(tempfile.mkdtemp(prefix="machgust_cosim_"))
    try:
        with single_blas_thread():
            fdm = load_fdm(scenario, aircraft, tmp, dt_s)
            trim(fdm, scenario.flight.mach, scenario.flight.altitude_m / FT)
            run = fdm.run
            t0 = time.perf_counter()
            for _ in range(steps):
                run()
            return steps / (time.perf_counter() - t0)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
