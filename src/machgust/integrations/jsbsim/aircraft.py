"""JSBSim aircraft of a scenario: rigid mass, inertia and quasi-steady aerodynamics from the Mach box.

What the generated aircraft models (and what it leaves to machgust, see :mod:`machgust.integrations.jsbsim.cosim`):

- mass, c.g. and pitch inertia of the structural model (:class:`~machgust.structure.ModalModel`);
  roll and yaw inertia from the point masses' spanwise arms (I_zz = I_xx + I_yy, thin aircraft);
- lift and pitching moment about the c.g., linear in α, q and α̇ at the flight Mach number:
  CL = CL0 + CLα α + (CLq q + CLα̇ α̇)·c/2U + CLδe δe, CM likewise (JSBSim's ``aero/ci2vel`` = c/2U),
  δe the Mach box's control named ``elevator`` when the scenario has one (:func:`rigid_aero`);
- a drag polar CD = CD0 + K (CL0 + CLα α)², K = 1/CLα (no leading-edge suction, supersonic);
- four turbine engines with flat thrust tables (thrust = throttle × rated thrust) and no fuel burn,
  rated at 2.5 × the estimated cruise drag per engine (the spool law makes thrust grow faster than
  the throttle); an elevator used by the trim;
- ``<external_reactions>``: ``machgust_lift`` (a force along −z of the wind axes, i.e. a lift, at the
  c.g.) and ``machgust_moment`` (a pitching moment about body y), both zero until machgust sets them.

Derivatives (``rigid_coefficients`` about x_ref = x_cg, per rad; k_c = ωc/U, the Mach box's low-k
expansion of a pitching (α = θ, q = θ̇) and a plunging (α = −ḣ/U) motion):

    CL_pitch(k) ≈ CLα + i (k_c/2)(CLq + CLα̇)        CL_plunge(h = c) ≈ −i k_c CLα + (k_c²/2) CLα̇

so CLα̇ = 2 Re CL_plunge / k_c² and CLq = 2 Im CL_pitch / k_c − CLα̇ (CM the same way; the
imaginary part of CM_pitch is the pitch damping CMq + CMα̇).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from machgust.errors import InputError
from machgust.scenario.schema import FT

IN = 0.0254
LB = 0.45359237
LBF = 4.4482216152605
SLUGFT2 = 1.3558179483314004
K_SMALL = 0.01
"""Reduced frequency (on c/2) at which the rate derivatives are taken from the Mach box."""
CD0 = 0.008
"""Zero-lift drag (assumed, typical of a slender supersonic transport)."""
N_ENGINES = 4
ELEVATOR_CL = 0.15
"""CLδe as a fraction of CLα (an assumed elevon of ~15 % of the lifting effectiveness)."""
ELEVATOR_ARM = 0.6
"""Elevator lift's arm behind the c.g. in reference chords (CMδe = −arm·CLδe)."""


@dataclass(frozen=True)
class RigidAero:
    """Quasi-steady rigid coefficients about the c.g. [1/rad]; rate terms per q·c/2U and α̇·c/2U."""

    cl0: float
    cl_alpha: float
    cl_q: float
    cl_alphadot: float
    cm0: float
    cm_alpha: float
    cm_q: float
    cm_alphadot: float
    cl_de: float
    cm_de: float
    cd0: float
    k_induced: float


@dataclass(frozen=True)
class GeneratedAircraft:
    """A written aircraft: ``name``, folders for ``load_model_with_paths`` and what went into it."""

    name: str
    aircraft_dir: Path
    engine_dir: Path
    aero: RigidAero
    mass_kg: float
    x_cg_m: float
    iyy_kgm2: float
    rated_thrust_n: float


ELEVATOR = "elevator"
"""The scenario's ``[[controls]]`` entry that JSBSim's elevator stands for (by name), if it has one."""


def elevator_control(scenario) -> str | None:
    """Return the name of the scenario's control that follows JSBSim's elevator (:data:`ELEVATOR`), or None."""
    return ELEVATOR if any(c.name == ELEVATOR for c in scenario.controls) else None


def rigid_aero(scenario, x_cg_m: float, mass_kg: float | None = None) -> RigidAero:
    """Return the quasi-steady rigid coefficients of ``scenario`` at its Mach number, about ``x_cg_m``.

    CLδe, CMδe are the Mach box's steady ones of the control named :data:`ELEVATOR` when the scenario
    has it (the surface the co-simulation block deflects with JSBSim's elevator), else the assumed
    :data:`ELEVATOR_CL`, :data:`ELEVATOR_ARM`. CM0 = −CMα α₁ with α₁ the α that carries the weight
    (``mass_kg``, default the structural model's) at the flight condition: the aircraft trims there with
    the elevator near zero, as a cambered or fuel-trimmed transport does (a flap elevator of the Mach
    box alone could not reach the trim of a flat plate within its travel).
    """
    from machgust.aero.coefficients import aero_from_scenario, rigid_coefficients

    ref = scenario.reference
    setup = aero_from_scenario(scenario)
    c = ref.chord_m
    k_b = K_SMALL * 2.0 * ref.b_ref_m / c  # rigid_coefficients' k is on b_ref; K_SMALL is on c/2
    elev = elevator_control(scenario)
    surfaces = [ctl for ctl in scenario.controls if ctl.name == elev]
    rc = rigid_coefficients(setup, [k_b], ref.area_m2, x_cg_m, c, controls=surfaces)
    kc = 2.0 * K_SMALL  # ωc/U
    cl_p, cm_p = rc.cl[0, 0], rc.cm[0, 0]
    cl_h, cm_h = rc.cl[0, 1], rc.cm[0, 1]
    cl_ad = 2.0 * cl_h.real / kc**2
    cm_ad = 2.0 * cm_h.real / kc**2
    cl_q = 2.0 * cl_p.imag / kc - cl_ad
    cm_q = 2.0 * cm_p.imag / kc - cm_ad
    if surfaces:
        assert rc.cl_delta is not None and rc.cm_delta is not None  # rigid_coefficients with controls
        cl_de, cm_de = float(rc.cl_delta[0, 0].real), float(rc.cm_delta[0, 0].real)
    else:
        cl_de = ELEVATOR_CL * rc.cl_alpha
        cm_de = -ELEVATOR_ARM * cl_de
    if mass_kg is None:
        from machgust.structure.modes import scenario_modal_model

        mass_kg = scenario_modal_model(scenario).mass_kg
    alpha_1 = mass_kg * 9.80665 / (scenario.flight.dynamic_pressure_pa * ref.area_m2) / rc.cl_alpha
    return RigidAero(cl0=0.0, cl_alpha=rc.cl_alpha, cl_q=float(cl_q), cl_alphadot=float(cl_ad),
                     cm0=-rc.cm_alpha * alpha_1,
                     cm_alpha=rc.cm_alpha, cm_q=float(cm_q), cm_alphadot=float(cm_ad), cl_de=cl_de,
                     cm_de=cm_de, cd0=CD0, k_induced=1.0 / rc.cl_alpha)


def write_aircraft(scenario, out_dir: str | Path, model=None, aero: RigidAero | None = None) -> GeneratedAircraft:
    """Write ``out_dir``/aircraft/NAME/NAME.xml and ``out_dir``/engine/ and return what was written."""
    from machgust.structure.modes import NO_STRUCTURE_HINT, scenario_modal_model

    if scenario.structure is None:
        raise InputError(f"{scenario.source}: no [structure] section; the aircraft's mass comes from it: "
                         f"{NO_STRUCTURE_HINT}")
    if model is None:
        model = scenario_modal_model(scenario)
    x_cg = model.x_cg_m
    aero = rigid_aero(scenario, x_cg, model.mass_kg) if aero is None else aero
    fl, ref = scenario.flight, scenario.reference
    name = "machgust_" + "".join(ch if ch.isalnum() else "_" for ch in scenario.name)
    out = Path(out_dir)
    adir, edir = out / "aircraft", out / "engine"
    (adir / name).mkdir(parents=True, exist_ok=True)
    edir.mkdir(parents=True, exist_ok=True)
    weight_n = model.mass_kg * 9.80665
    cl_trim = weight_n / (fl.dynamic_pressure_pa * ref.area_m2)
    drag = fl.dynamic_pressure_pa * ref.area_m2 * (aero.cd0 + aero.k_induced * cl_trim**2)
    rated = drag / 0.4 / N_ENGINES
    y, m = model.node_xy, model.node_mass
    ixx = 2.0 * float(m @ y[:, 1] ** 2)
    iyy = model.iyy_cg_kgm2
    (adir / name / f"{name}.xml").write_text(_aircraft_xml(name, scenario, aero, model.mass_kg, x_cg, ixx, iyy))
    (edir / "machgust_turbine.xml").write_text(_engine_xml(rated))
    (edir / "machgust_direct.xml").write_text('<?xml version="1.0"?>\n<direct name="machgust_direct"/>\n')
    return GeneratedAircraft(name, adir, edir, aero, model.mass_kg, x_cg, iyy, rated)


def _loc(x_m: float, z_m: float = 0.0) -> str:
    return (f'<location unit="IN"><x>{x_m / IN:.6f}</x><y>0</y><z>{z_m / IN:.6f}</z></location>')


def _term(name: str, factors: list[str], value: float) -> str:
    props = "".join(f"<property>{f}</property>" for f in factors)
    return f'<function name="aero/coefficient/{name}"><product>{props}<value>{value!r}</value></product></function>'


def _aircraft_xml(name, scenario, a: RigidAero, mass_kg, x_cg, ixx, iyy) -> str:
    ref = scenario.reference
    span = 2.0 * max(s.root_le_m[1] + s.semispan_m for s in scenario.surfaces)
    qs = ["aero/qbar-psf", "metrics/Sw-sqft"]
    qsc = qs + ["metrics/cbarw-ft"]
    engines = "".join(
        f'<engine file="machgust_turbine">{_loc(x_cg)}<orient unit="DEG"><pitch>0</pitch><roll>0</roll>'
        f'<yaw>0</yaw></orient><feed>0</feed><thruster file="machgust_direct">{_loc(x_cg)}'
        f'<orient unit="DEG"><pitch>0</pitch><roll>0</roll><yaw>0</yaw></orient></thruster></engine>'
        for _ in range(N_ENGINES))
    cl_alpha_expr = (f"<sum><value>{a.cl0!r}</value><product><property>aero/alpha-rad</property>"
                     f"<value>{a.cl_alpha!r}</value></product></sum>")
    return f"""<?xml version="1.0"?>
<!-- Generated by machgust jsbsim-aircraft from {scenario.name} (M {scenario.flight.mach:g}); see
     machgust.integrations.jsbsim.aircraft for what it models. Rigid aerodynamics only: machgust adds elastic and
     unsteady increments through the external reactions machgust_lift and machgust_moment. -->
<fdm_config name="{name}" version="2.0" release="ALPHA">
 <fileheader><author>machgust</author><description>{name}</description></fileheader>
 <metrics>
  <wingarea unit="FT2">{ref.area_m2 / FT**2:.6f}</wingarea>
  <wingspan unit="FT">{span / FT:.6f}</wingspan>
  <chord unit="FT">{ref.chord_m / FT:.6f}</chord>
  <htailarea unit="FT2">0</htailarea><htailarm unit="FT">0</htailarm>
  <vtailarea unit="FT2">0</vtailarea><vtailarm unit="FT">0</vtailarm>
  <location name="AERORP" unit="IN"><x>{x_cg / IN:.6f}</x><y>0</y><z>0</z></location>
  <location name="EYEPOINT" unit="IN"><x>{0.05 * x_cg / IN:.6f}</x><y>0</y><z>0</z></location>
  <location name="VRP" unit="IN"><x>0</x><y>0</y><z>0</z></location>
 </metrics>
 <mass_balance>
  <ixx unit="SLUG*FT2">{ixx / SLUGFT2:.6f}</ixx>
  <iyy unit="SLUG*FT2">{iyy / SLUGFT2:.6f}</iyy>
  <izz unit="SLUG*FT2">{(ixx + iyy) / SLUGFT2:.6f}</izz>
  <emptywt unit="LBS">{mass_kg / LB:.6f}</emptywt>
  <location name="CG" unit="IN"><x>{x_cg / IN:.6f}</x><y>0</y><z>0</z></location>
 </mass_balance>
 <ground_reactions/>
 <external_reactions>
  <force name="machgust_lift" frame="WIND">{_loc(x_cg)}<direction><x>0</x><y>0</y><z>-1</z></direction></force>
  <moment name="machgust_moment" frame="BODY"><direction><x>0</x><y>1</y><z>0</z></direction></moment>
 </external_reactions>
 <propulsion>
  {engines}
  <tank type="FUEL" number="0">{_loc(x_cg)}<capacity unit="LBS">1000</capacity>
   <contents unit="LBS">1000</contents></tank>
 </propulsion>
 <flight_control name="machgust">
  <channel name="Pitch">
   <summer name="fcs/pitch-trim-sum"><input>fcs/elevator-cmd-norm</input><input>fcs/pitch-trim-cmd-norm</input>
    <clipto><min>-1</min><max>1</max></clipto></summer>
   <aerosurface_scale name="fcs/elevator-control"><input>fcs/pitch-trim-sum</input>
    <range><min>-0.35</min><max>0.35</max></range><output>fcs/elevator-pos-rad</output></aerosurface_scale>
  </channel>
 </flight_control>
 <aerodynamics>
  <axis name="LIFT">
   {_term("CL0", qs, a.cl0)}
   {_term("CLalpha", qs + ["aero/alpha-rad"], a.cl_alpha)}
   {_term("CLq", qs + ["aero/ci2vel", "velocities/q-aero-rad_sec"], a.cl_q)}
   {_term("CLadot", qs + ["aero/ci2vel", "aero/alphadot-rad_sec"], a.cl_alphadot)}
   {_term("CLde", qs + ["fcs/elevator-pos-rad"], a.cl_de)}
  </axis>
  <axis name="DRAG">
   {_term("CD0", qs, a.cd0)}
   <function name="aero/coefficient/CDi"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property>
    <value>{a.k_induced!r}</value>{cl_alpha_expr}{cl_alpha_expr}</product></function>
  </axis>
  <axis name="PITCH">
   {_term("Cm0", qsc, a.cm0)}
   {_term("Cmalpha", qsc + ["aero/alpha-rad"], a.cm_alpha)}
   {_term("Cmq", qsc + ["aero/ci2vel", "velocities/q-aero-rad_sec"], a.cm_q)}
   {_term("Cmadot", qsc + ["aero/ci2vel", "aero/alphadot-rad_sec"], a.cm_alphadot)}
   {_term("Cmde", qsc + ["fcs/elevator-pos-rad"], a.cm_de)}
  </axis>
 </aerodynamics>
</fdm_config>
"""


def _engine_xml(rated_n: float) -> str:
    """Return a turbine whose thrust is throttle × rated thrust everywhere, burning no fuel."""
    rated = rated_n / LBF
    rows = "\n".join(f"     {m:.1f} " + " ".join(["{v}"] * 4) for m in (0.0, 1.0, 2.0, 3.0, 4.0))
    alts = "       -10000 0 50000 100000"

    def table(v: float) -> str:
        return (f"<table><independentVar lookup=\"row\">velocities/mach</independentVar>"
                f"<independentVar lookup=\"column\">atmosphere/density-altitude</independentVar>"
                f"<tableData>\n{alts}\n{rows.format(v=v)}\n</tableData></table>")

    return f"""<?xml version="1.0"?>
<!-- machgust: a flat-rated turbine (thrust = throttle x milthrust at any Mach and altitude), no fuel burn. -->
<turbine_engine name="machgust_turbine">
 <milthrust>{rated:.3f}</milthrust>
 <bypassratio>0.0</bypassratio><tsfc>0.0</tsfc>
 <idlen1>30.0</idlen1><idlen2>60.0</idlen2><maxn1>100.0</maxn1><maxn2>100.0</maxn2>
 <augmented>0</augmented><injected>0</injected>
 <function name="IdleThrust">{table(0.0)}</function>
 <function name="MilThrust">{table(1.0)}</function>
</turbine_engine>
"""


def trim_alpha_estimate_deg(scenario, aero: RigidAero, mass_kg: float) -> float:
    """Return the α [deg] that balances the weight with CL0 + CLα α (a check on the trim)."""
    cl = mass_kg * 9.80665 / (scenario.flight.dynamic_pressure_pa * scenario.reference.area_m2)
    return math.degrees((cl - aero.cl0) / aero.cl_alpha)


__all__ = ["GeneratedAircraft", "RigidAero", "rigid_aero", "write_aircraft", "trim_alpha_estimate_deg"]
