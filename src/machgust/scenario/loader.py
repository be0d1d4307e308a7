"""Scenario files: TOML in, frozen dataclasses out, every value checked and converted to SI.

A scenario has the sections ``[flight]``, ``[reference]``, ``[[surfaces]]`` (one table per trapezoidal
panel of the starboard half), ``[aero]``, the optional ``[[controls]]`` (control surfaces on those panels,
:mod:`machgust.scenario.controls`) and the optional sections of :data:`SECTION_READERS`
(``[structure]``, ...). Lengths are written with ``_m`` or ``_ft`` keys, angles with ``_deg`` keys.
Errors are one line starting with the key path, e.g. ``surfaces[1].le_sweep_deg: 95 is not in [-89, 89]``.
"""

from __future__ import annotations

import difflib
import importlib
import logging
import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from types import MappingProxyType
from typing import TypedDict, TypeVar, Unpack

import numpy as np

from machgust.errors import InputError, ScenarioError
from machgust.scenario.atmosphere import isa
from machgust.scenario.checks import planform_warnings
from machgust.scenario.controls import ControlSurface, read_controls
from machgust.scenario.polygon import clip_convex, polygon_area
from machgust.scenario.schema import FT, KT, Table, with_units

log = logging.getLogger(__name__)

#: Sections read here, in the order they are read.
CORE_SECTIONS: tuple[str, ...] = ("flight", "surfaces", "reference", "aero", "controls")

#: Optional sections owned by other stages: name -> ``"module:function"``; the function takes the section's
#: :class:`~machgust.schema.Table` and returns a frozen spec. It is imported only when the section is present.
#: Adding a section is one line here; its value is then ``Scenario.section(name)``.
SECTION_READERS: dict[str, str] = {
    "structure": "machgust.structure.modes:structure_from_table",
    "turbulence": "machgust.gust.section:turbulence_from_table",
}

MACH_MAX = 20.0  # beyond this linear supersonic theory (and the ideal-gas ISA) is meaningless [-]
DEFAULT_CHORDWISE_BOXES = 40
CHORDWISE_BOXES_RANGE = (4, 2000)
CONVERGENCE_CHOICES = ("richardson", "none")
OVERLAP_REL_TOL = 1e-6  # overlap area, relative to the smaller panel, tolerated as round-off [-]

_LENGTH_UNITS = {"_m": 1.0, "_ft": FT}
_AREA_UNITS = {"_m2": 1.0, "_ft2": FT * FT}
_SPEED_UNITS = {"_mps": 1.0, "_kt": KT}

# Every key of each core table (Table.expect): a misspelling is reported with the closest of them.
FLIGHT_KEYS = ("mach", *with_units("altitude", _LENGTH_UNITS), "density_kgm3", *with_units("velocity", _SPEED_UNITS))
REFERENCE_KEYS = (*with_units("chord", _LENGTH_UNITS), *with_units("area", _AREA_UNITS),
                  *with_units("x", _LENGTH_UNITS))
SURFACE_KEYS = ("name", "component", *with_units("root_le", _LENGTH_UNITS), *with_units("root_chord", _LENGTH_UNITS),
                *with_units("tip_chord", _LENGTH_UNITS), *with_units("semispan", _LENGTH_UNITS), "le_sweep_deg")
AERO_KEYS = (*with_units("box_chord", _LENGTH_UNITS), "chordwise_boxes", "interference", "convergence",
             "reduced_frequencies", "max_frequency_hz")


@dataclass(frozen=True)
class Flight:
    """Flight condition.

    Attributes
    ----------
    mach : float
        Free-stream Mach number M > 1 [-].
    altitude_m : float
        Pressure (geopotential) altitude [m].
    density_kgm3 : float
        Air density ρ [kg/m³] (ISA unless overridden).
    speed_of_sound_mps : float
        Speed of sound a [m/s] (ISA).
    velocity_mps : float
        True airspeed U [m/s] (M·a unless overridden).
    temperature_k : float
        Static temperature [K] (ISA).
    pressure_pa : float
        Static pressure [Pa] (ISA).
    """

    mach: float
    altitude_m: float
    density_kgm3: float
    speed_of_sound_mps: float
    velocity_mps: float
    temperature_k: float
    pressure_pa: float

    @property
    def beta(self) -> float:
        """Return β = √(M² − 1) [-]."""
        return math.sqrt(self.mach * self.mach - 1.0)

    @property
    def dynamic_pressure_pa(self) -> float:
        """Return q = ½ρU² [Pa]."""
        return 0.5 * self.density_kgm3 * self.velocity_mps**2


@dataclass(frozen=True)
class Reference:
    """Reference quantities for coefficients and reduced frequency.

    Attributes
    ----------
    chord_m : float
        Reference chord c_ref [m].
    area_m2 : float
        Reference area S_ref, both halves [m²].
    x_m : float
        Moment reference x_ref [m], positive aft.
    """

    chord_m: float
    area_m2: float
    x_m: float

    @property
    def b_ref_m(self) -> float:
        """Return the reference semichord b_ref = c_ref / 2 [m] (the paper's b_r)."""
        return 0.5 * self.chord_m


@dataclass(frozen=True)
class Surface:
    """One trapezoidal panel of the starboard half, in z = 0, with streamwise root and tip.

    Attributes
    ----------
    name : str
        Unique panel name.
    component : str
        Lifting surface the panel belongs to; panels of one component are solved together when
        interference is off.
    root_le_m : tuple[float, float]
        Root leading-edge point (x, y) [m], y >= 0.
    root_chord_m : float
        Root chord [m], > 0.
    tip_chord_m : float
        Tip chord [m], >= 0 (0 = pointed tip).
    semispan_m : float
        Spanwise extent of the panel [m], > 0.
    le_sweep_rad : float
        Leading-edge sweep angle [rad], positive swept back, in [-89°, 89°].
    """

    name: str
    component: str
    root_le_m: tuple[float, float]
    root_chord_m: float
    tip_chord_m: float
    semispan_m: float
    le_sweep_rad: float

    def corners(self) -> np.ndarray:
        """Return the corners root LE, tip LE, tip TE, root TE, ``float (4, 2)`` of (x, y) [m]."""
        x0, y0 = self.root_le_m
        x_tip = x0 + self.semispan_m * math.tan(self.le_sweep_rad)
        y_tip = y0 + self.semispan_m
        return np.array(
            [
                [x0, y0],
                [x_tip, y_tip],
                [x_tip + self.tip_chord_m, y_tip],
                [x0 + self.root_chord_m, y0],
            ]
        )

    @property
    def area_m2(self) -> float:
        """Return the planform area of this panel, one side only [m²]."""
        return 0.5 * (self.root_chord_m + self.tip_chord_m) * self.semispan_m


@dataclass(frozen=True)
class AeroOptions:
    """Mach-box options.

    Attributes
    ----------
    chordwise_boxes : int or None
        Boxes along the configuration's overall streamwise length; None when ``box_chord_m`` is given.
    box_chord_m : float or None
        Box chord [m]; None when ``chordwise_boxes`` is given.
    interference : bool
        Solve all components together (interference: the downwash of upstream surfaces on downstream
        ones, canard → wing, wing → tail); false solves each component alone.
    convergence : str
        ``"richardson"`` (extrapolate in the box size) or ``"none"``.
    reduced_frequencies : tuple[float, ...] or None
        Reduced frequencies k = ω·c_ref/(2U) [-], or None for the command's default list.
    max_frequency_hz : float or None
        Top of the GAF tables of ``psd`` and the time model [Hz]; None for
        :data:`machgust.aero.gaf.BAND_FACTOR` × the highest natural frequency.
    """

    chordwise_boxes: int | None
    box_chord_m: float | None
    interference: bool
    convergence: str
    reduced_frequencies: tuple[float, ...] | None
    max_frequency_hz: float | None = None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario, all values in SI units and radians.

    Attributes
    ----------
    name : str
        Scenario name (the file's stem).
    source : str
        Where the text came from (the file's path).
    text : str
        The file's full text, verbatim, for logs.
    flight : Flight
    reference : Reference
    surfaces : tuple[Surface, ...]
        Panels of the starboard half, in file order.
    aero : AeroOptions
    controls : tuple[ControlSurface, ...]
        Control surfaces (``[[controls]]``), in file order; empty without that section.
    structure : object or None
        The ``[structure]`` spec (see :mod:`machgust.structure.modes`), None without that section.
    extra : Mapping[str, object]
        Specs of the other optional sections present (see :data:`SECTION_READERS`).
    """

    name: str
    source: str
    text: str
    flight: Flight
    reference: Reference
    surfaces: tuple[Surface, ...]
    aero: AeroOptions
    controls: tuple[ControlSurface, ...] = ()
    structure: object | None = None
    extra: Mapping[str, object] = field(default_factory=lambda: MappingProxyType({}))

    def section(self, name: str) -> object | None:
        """Return the spec of optional section ``name``, None when the file does not have it."""
        if name == "structure":
            return self.structure
        return self.extra.get(name)

    @property
    def components(self) -> tuple[str, ...]:
        """Return the component names in order of first appearance."""
        return tuple(dict.fromkeys(s.component for s in self.surfaces))

    @property
    def planform_area_m2(self) -> float:
        """Return the total planform area of all panels, both halves [m²]."""
        return 2.0 * sum(s.area_m2 for s in self.surfaces)


def load_scenario(path: str | PathLike[str]) -> Scenario:
    """Return the scenario read from the TOML file at ``path``.

    Raises
    ------
    InputError
        If the file cannot be read.
    ScenarioError
        If its content is not valid TOML or not a valid scenario.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"{p}: cannot read the scenario file: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not UTF-8 text (byte {exc.start})") from None
    return parse_scenario(text, name=p.stem, source=str(p))


def parse_scenario(text: str, name: str, source: str) -> Scenario:
    """Return the scenario written in TOML ``text``.

    Parameters
    ----------
    text : str
        TOML text of the scenario.
    name : str
        Scenario name (usually the file's stem).
    source : str
        Where the text came from, used in syntax-error messages.

    Planform areas or chords far from the reference values (:mod:`machgust.scenario.checks`, the usual
    unit mistakes) are logged as warnings.

    Raises
    ------
    ScenarioError
        On a syntax error (naming ``source`` and the line) or any missing, unknown, mistyped or
        out-of-range key (naming the key path).
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: invalid TOML: {exc}") from None
    known = (*CORE_SECTIONS, *SECTION_READERS)
    for key in data:
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
            hint = f"; did you mean [{close[0]}]?" if close else ""
            raise ScenarioError(f"{key}: unknown section or key (known sections: {', '.join(sorted(known))}){hint}")
    root = Table(data, "")
    flight = _read_flight(root.take_table("flight"))
    surfaces = _read_surfaces(root.take_tables("surfaces"))
    reference = _read_reference(root.take_table("reference"), 2.0 * sum(s.area_m2 for s in surfaces))
    aero = _read_aero(root.take_table("aero", None))
    controls = read_controls(root.take_tables("controls", None), surfaces)
    for message in planform_warnings(surfaces, reference):
        log.warning("%s", message)
    extras: dict[str, object] = {}
    for section, target in SECTION_READERS.items():
        if root.has(section):
            table = root.take_table(section)
            extras[section] = _reader(target)(table)
            table.finish()
    root.finish()
    return Scenario(
        name=name,
        source=source,
        text=text,
        flight=flight,
        reference=reference,
        surfaces=surfaces,
        aero=aero,
        controls=controls,
        structure=extras.pop("structure", None),
        extra=MappingProxyType(extras),
    )


def _reader(target: str) -> Callable[[Table], object]:
    module, _, function = target.partition(":")
    return getattr(importlib.import_module(module), function)


def _unit_key(t: Table, base: str, units: Mapping[str, float], required: bool) -> tuple[str | None, float]:
    """Return the one key of ``base + suffix`` present in ``t`` and its scale to SI, or (None, 1)."""
    present = [base + suffix for suffix in units if t.has(base + suffix)]
    for suffix in units:
        if not t.has(base + suffix):
            t.take_float(base + suffix, None)  # only marks the key as known, for unknown-key hints
    if len(present) > 1:
        raise ScenarioError(f"{t.path(present[1])}: give only one of {', '.join(present)}")
    if not present:
        if required:
            raise ScenarioError(f"{t.path(' or '.join(base + s for s in units))}: missing (required)")
        return None, 1.0
    key = present[0]
    return key, units[key[len(base) :]]


class _Limits(TypedDict, total=False):
    """Range limits of :meth:`Table.take_float`."""

    lo: float
    hi: float
    lo_open: bool
    hi_open: bool


_Default = TypeVar("_Default", float, None)


def _take_scaled(t: Table, base: str, units: Mapping[str, float], **limits: Unpack[_Limits]) -> float:
    """Return the required value of ``base_<unit>`` in SI; ``limits`` apply to the value as written."""
    key, scale = _unit_key(t, base, units, required=True)
    return t.take_float(str(key), scale=scale, **limits)


def _take_scaled_or(
    t: Table, base: str, units: Mapping[str, float], default: _Default, **limits: Unpack[_Limits]
) -> float | _Default:
    """Return the value of ``base_<unit>`` in SI, or ``default`` when absent."""
    key, scale = _unit_key(t, base, units, required=False)
    if key is None:
        return default
    return t.take_float(key, scale=scale, **limits)


def _read_flight(t: Table) -> Flight:
    t.expect(FLIGHT_KEYS)
    mach = t.take_float("mach")
    if mach <= 1.0:
        raise ScenarioError(
            f"{t.path('mach')}: {mach:g} is not supersonic; the Mach box is a supersonic method, "
            "so mach must be > 1 (M >= ~1.1 is practical)"
        )
    if mach > MACH_MAX:
        raise ScenarioError(f"{t.path('mach')}: {mach:g} is not in (1, {MACH_MAX:g}]")
    key, scale = _unit_key(t, "altitude", _LENGTH_UNITS, required=True)
    altitude_m = t.take_float(str(key), scale=scale)
    atm = isa(altitude_m, where=t.path(str(key)), unit=scale)
    density = t.take_float("density_kgm3", None, lo=0.0, lo_open=True)
    velocity = _take_scaled_or(t, "velocity", _SPEED_UNITS, None, lo=0.0, lo_open=True)
    t.finish()
    return Flight(
        mach=mach,
        altitude_m=altitude_m,
        density_kgm3=atm.density_kgm3 if density is None else density,
        speed_of_sound_mps=atm.speed_of_sound_mps,
        velocity_mps=mach * atm.speed_of_sound_mps if velocity is None else velocity,
        temperature_k=atm.temperature_k,
        pressure_pa=atm.pressure_pa,
    )


def _read_reference(t: Table, planform_area_m2: float) -> Reference:
    t.expect(REFERENCE_KEYS)
    chord = _take_scaled(t, "chord", _LENGTH_UNITS, lo=0.0, lo_open=True)
    area = _take_scaled_or(t, "area", _AREA_UNITS, planform_area_m2, lo=0.0, lo_open=True)
    x = t.take_length("x")
    t.finish()
    return Reference(chord_m=chord, area_m2=float(area), x_m=x)


def _read_surfaces(tables: list[Table]) -> tuple[Surface, ...]:
    if not tables:
        raise ScenarioError("surfaces: at least one [[surfaces]] table is required")
    surfaces: list[Surface] = []
    for t in tables:
        surface = _read_surface(t)
        for i, other in enumerate(surfaces):
            if other.name == surface.name:
                raise ScenarioError(f"{t.path('name')}: {surface.name!r} is already used by surfaces[{i}]")
        surfaces.append(surface)
    _check_overlaps(surfaces)
    return tuple(surfaces)


def _read_surface(t: Table) -> Surface:
    t.expect(SURFACE_KEYS)
    name = t.take_str("name")
    if not name.strip():
        raise ScenarioError(f"{t.path('name')}: must not be empty")
    component = t.take_str("component", name)
    if not component.strip():
        raise ScenarioError(f"{t.path('component')}: must not be empty")
    key = str(_unit_key(t, "root_le", _LENGTH_UNITS, required=True)[0])
    scale = _LENGTH_UNITS[key[len("root_le") :]]
    x0, y0 = t.take_floats(key, length=2)
    if y0 < 0.0:
        raise ScenarioError(
            f"{t.path(key)}[1]: {y0:g} is not in [0, inf); give the starboard half (y >= 0), "
            "the configuration is mirrored about y = 0"
        )
    root_chord = _take_scaled(t, "root_chord", _LENGTH_UNITS, lo=0.0, lo_open=True)
    tip_chord = _take_scaled(t, "tip_chord", _LENGTH_UNITS, lo=0.0)
    semispan = _take_scaled(t, "semispan", _LENGTH_UNITS, lo=0.0, lo_open=True)
    sweep = t.take_angle("le_sweep", lo=-89.0, hi=89.0)
    t.finish()
    return Surface(
        name=name,
        component=component,
        root_le_m=(x0 * scale, y0 * scale),
        root_chord_m=root_chord,
        tip_chord_m=tip_chord,
        semispan_m=semispan,
        le_sweep_rad=sweep,
    )


def _read_aero(t: Table) -> AeroOptions:
    t.expect(AERO_KEYS)
    box_key, scale = _unit_key(t, "box_chord", _LENGTH_UNITS, required=False)
    if box_key is not None and t.has("chordwise_boxes"):
        raise ScenarioError(f"{t.path(box_key)}: give only one of chordwise_boxes, {box_key}")
    lo, hi = CHORDWISE_BOXES_RANGE
    boxes = t.take_int("chordwise_boxes", None if box_key else DEFAULT_CHORDWISE_BOXES, lo=lo, hi=hi)
    box_chord = None if box_key is None else t.take_float(box_key, lo=0.0, lo_open=True, scale=scale)
    interference = t.take_bool("interference", True)
    convergence = t.take_str("convergence", "richardson", choices=CONVERGENCE_CHOICES)
    ks = t.take_floats("reduced_frequencies", None, lo=0.0, min_length=1)
    f_top = t.take_float("max_frequency_hz", None, lo=0.0, lo_open=True)
    t.finish()
    return AeroOptions(
        chordwise_boxes=boxes,
        box_chord_m=box_chord,
        interference=interference,
        convergence=convergence,
        reduced_frequencies=ks,
        max_frequency_hz=f_top,
    )


def _check_overlaps(surfaces: list[Surface]) -> None:
    """Raise if two panels share plan-view area; sharing an edge (a cranked wing) is fine."""
    corners = [s.corners() for s in surfaces]
    for j in range(len(surfaces)):
        for i in range(j):
            common = polygon_area(clip_convex(corners[j], corners[i]))
            if common > OVERLAP_REL_TOL * min(surfaces[i].area_m2, surfaces[j].area_m2):
                raise ScenarioError(
                    f"surfaces[{j}]: {surfaces[j].name!r} overlaps surfaces[{i}] {surfaces[i].name!r} "
                    f"by {common:.4g} m² in plan view; panels may share an edge but not area"
                )
