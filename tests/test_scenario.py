"""Scenario reading: the shipped scenarios, unit equivalence, defaults and every bad-input message."""

import math
import sys
import types
from dataclasses import astuple

import pytest
from numpy.testing import assert_allclose

from helpers import SEED, SST, WING_TAIL
from machgust.errors import InputError, ScenarioError
from machgust.scenario.loader import SECTION_READERS, load_scenario, parse_scenario
from machgust.scenario.schema import FT

BASE = WING_TAIL


def parse(text):
    return parse_scenario(text, name="t", source="t.toml")


def edit(old, new, text=BASE):
    assert old in text, old
    return text.replace(old, new, 1)


# ---------------------------------------------------------------- the shipped scenarios


def test_seed_wing_tail_scenario():
    sc = load_scenario(SEED)
    assert sc.name == "seed_wing_tail_m25"
    assert sc.flight.mach == 2.5
    assert_allclose(sc.flight.altitude_m, 65000 * FT)
    assert_allclose(sc.flight.beta, math.sqrt(5.25))
    assert_allclose(sc.flight.velocity_mps, 2.5 * sc.flight.speed_of_sound_mps)
    wing, tail = sc.surfaces
    assert (wing.component, tail.component) == ("wing", "tail")
    # The paper's planform parameters: untapered 20° wing of AR 1.5, 25° tail of AR 1.3045.
    assert wing.root_chord_m == wing.tip_chord_m
    assert_allclose(math.degrees(wing.le_sweep_rad), 20.0)
    assert_allclose((2 * wing.semispan_m) ** 2 / (2 * wing.area_m2), 1.5, rtol=1e-12)
    assert_allclose(math.degrees(tail.le_sweep_rad), 25.0)
    assert_allclose((2 * tail.semispan_m) ** 2 / (2 * tail.area_m2), 1.3045, rtol=1e-12)
    assert tail.root_le_m[0] > wing.root_le_m[0] + wing.root_chord_m  # behind the wing
    assert sc.aero.chordwise_boxes == 60
    assert sc.text.startswith("# Seed paper")


def test_sst_scenario():
    sc = load_scenario(SST)
    assert (sc.flight.mach, sc.flight.altitude_m) == (2.7, 61000 * FT)
    assert sc.components == ("wing", "tail")
    by_name = {s.name: s for s in sc.surfaces}
    assert_allclose(math.degrees(by_name["wing_in"].le_sweep_rad), 72.0)
    # The crank: the outer panel's root edge is the glove's tip edge.
    inner, outer = by_name["wing_in"].corners(), by_name["wing_out"].corners()
    assert_allclose(outer[0], inner[1], atol=1e-6)
    assert_allclose(outer[3], inner[2], atol=1e-6)
    span_ft = 2 * max(s.corners()[:, 1].max() for s in sc.surfaces) / FT
    length_ft = max(s.corners()[:, 0].max() for s in sc.surfaces) / FT
    assert 130 < span_ft < 150 and 280 < length_ft < 310
    assert sc.structure is not None and sc.structure.preset == "sst"


# ---------------------------------------------------------------- values, units, defaults


def test_base_values_and_defaults():
    sc = parse(BASE)
    assert sc.aero.chordwise_boxes == 40 and sc.aero.box_chord_m is None
    assert sc.aero.interference is True and sc.aero.convergence == "richardson"
    assert sc.aero.reduced_frequencies is None
    wing, tail = sc.surfaces
    assert (wing.component, tail.component) == ("wing", "tail")  # default: the name
    assert_allclose(sc.reference.area_m2, 2 * (4.5 + 0.75))  # both halves, all panels
    assert sc.reference.b_ref_m == 1.0
    assert_allclose(sc.flight.dynamic_pressure_pa, 0.5 * sc.flight.density_kgm3 * sc.flight.velocity_mps**2)
    x_tip = 3 * math.tan(math.radians(30))
    assert_allclose(wing.corners(), [[0, 0], [x_tip, 3], [x_tip + 1, 3], [2, 0]])


def test_feet_and_metres_are_equivalent():
    metric = parse(BASE)
    feet = BASE
    for key, value in [
        ("altitude_m = 15000.0", f"altitude_ft = {15000.0 / FT!r}"),
        ("chord_m = 2.0", f"chord_ft = {2.0 / FT!r}\narea_ft2 = {10.5 / FT**2!r}"),
        ("x_m = 1.0", f"x_ft = {1.0 / FT!r}"),
        ("root_le_m = [6.0, 0.0]", f"root_le_ft = [{6.0 / FT!r}, 0.0]"),
        ("root_chord_m = 2.0", f"root_chord_ft = {2.0 / FT!r}"),
        ("tip_chord_m = 1.0", f"tip_chord_ft = {1.0 / FT!r}"),
        ("semispan_m = 3.0", f"semispan_ft = {3.0 / FT!r}"),
    ]:
        feet = edit(key, value, feet)
    imperial = parse(feet)
    assert_allclose(astuple(imperial.flight), astuple(metric.flight), rtol=1e-12)
    ref_i, ref_m = imperial.reference, metric.reference
    assert_allclose(
        [ref_i.chord_m, ref_i.area_m2, ref_i.x_m], [ref_m.chord_m, ref_m.area_m2, ref_m.x_m], rtol=1e-14
    )
    for a, b in zip(imperial.surfaces, metric.surfaces, strict=True):
        assert_allclose(a.corners(), b.corners(), rtol=1e-14, atol=1e-14)
        assert_allclose(a.area_m2, b.area_m2, rtol=1e-14)


def test_overrides_and_aero_options():
    text = edit("altitude_m = 15000.0", "altitude_m = 15000.0\ndensity_kgm3 = 0.2\nvelocity_kt = 1000")
    text += '\n[aero]\nbox_chord_ft = 1.0\ninterference = false\nconvergence = "none"\n'
    text += "reduced_frequencies = [0, 0.1, 0.5]\n"
    sc = parse(text)
    assert sc.flight.density_kgm3 == 0.2
    assert_allclose(sc.flight.velocity_mps, 1000 * 1852 / 3600)
    assert sc.flight.mach == 2.0  # the Mach number still drives the aerodynamics
    assert sc.aero.chordwise_boxes is None and sc.aero.box_chord_m == FT
    assert sc.aero.interference is False and sc.aero.convergence == "none"
    assert sc.aero.reduced_frequencies == (0.0, 0.1, 0.5)


def test_shared_component_and_cranked_edge():
    text = (
        BASE
        + """
[[surfaces]]
name = "wing_out"
component = "wing"
root_le_m = [1.7320508075688772, 3.0]
root_chord_m = 1.0
tip_chord_m = 0.5
semispan_m = 1.0
le_sweep_deg = 10.0
"""
    )
    sc = parse(text)
    assert sc.components == ("wing", "tail")
    assert [s.component for s in sc.surfaces] == ["wing", "tail", "wing"]


def test_zero_tip_chord_is_a_pointed_tip():
    sc = parse(edit("tip_chord_m = 1.0", "tip_chord_m = 0.0"))
    wing = sc.surfaces[0]
    assert wing.tip_chord_m == 0.0
    assert_allclose(wing.area_m2, 3.0)
    c = wing.corners()
    assert_allclose(c[1], c[2])


def test_symmetric_panels_touching_the_centreline_edge_are_fine():
    # A strip along the centreline and a panel beside it share the edge y = 0.5.
    text = (
        edit("root_le_m = [0.0, 0.0]", "root_le_m = [0.0, 0.5]")
        + """
[[surfaces]]
name = "body"
component = "wing"
root_le_m = [-1.0, 0.0]
root_chord_m = 10.0
tip_chord_m = 10.0
semispan_m = 0.5
le_sweep_deg = 0.0
"""
    )
    text = edit("root_le_m = [6.0, 0.0]", "root_le_m = [9.5, 0.5]", text)
    assert len(parse(text).surfaces) == 3


def test_registry_lists_structure():
    assert SECTION_READERS["structure"].startswith("machgust.structure.modes:")


# ---------------------------------------------------------------- bad input: one line, naming the key

INF = r"inf[\])]"  # the open upper end of a range
# (text to replace in BASE, or None to append; replacement; pattern the message must match)
BAD = [
    (
        "mach = 2.0",
        "mach = 0.9",
        r"^flight\.mach: 0\.9 is not supersonic.*supersonic method.*1\.1 is practical",
    ),
    ("mach = 2.0", "mach = 1.0", r"^flight\.mach: 1 is not supersonic"),
    ("mach = 2.0", "mach = 25.0", r"^flight\.mach: 25 is not in \(1, 20\]"),
    ("mach = 2.0", 'mach = "fast"', r"^flight\.mach: expected a number, got 'fast'"),
    ("mach = 2.0\n", "", r"^flight\.mach: missing \(required\)"),
    ("altitude_m = 15000.0", "altitude_m = 6e4", r"^flight\.altitude_m: 60000 is not in \[-5000, 47000\]"),
    ("altitude_m = 15000.0", "altitude_ft = 200000", r"^flight\.altitude_ft: 200000 is not in"),
    ("altitude_m = 15000.0", "altitude_m = 1.0\naltitude_ft = 3.0", r"^flight\.altitude_ft: give only one"),
    ("altitude_m = 15000.0\n", "", r"^flight\.altitude_m or altitude_ft: missing"),
    ("altitude_m = 15000.0", "altitude_m = 1e4\ndensity_kgm3 = -1", r"^flight\.density_kgm3: -1 is not"),
    ("altitude_m = 15000.0", "altitude_m = 1e4\nvelocity_mps = 0", r"^flight\.velocity_mps: 0 is not"),
    ("chord_m = 2.0", "chord_m = 0.0", r"^reference\.chord_m: 0 is not in \(0, " + INF),
    ("chord_m = 2.0", "chord_ft = -3", r"^reference\.chord_ft: -3 is not in \(0, " + INF),
    ("chord_m = 2.0\n", "", r"^reference\.chord_m or chord_ft: missing"),
    ("x_m = 1.0\n", "", r"^reference\.x_m or x_ft: missing"),
    ("x_m = 1.0", "x_m = 1.0\narea_m2 = 0", r"^reference\.area_m2: 0 is not in \(0, " + INF),
    ("root_chord_m = 2.0", "root_chord_m = 0.0", r"^surfaces\[0\]\.root_chord_m: 0 is not in \(0, " + INF),
    (
        "root_chord_m = 1.0",
        "root_chord_ft = -1.0",
        r"^surfaces\[1\]\.root_chord_ft: -1 is not in \(0, " + INF,
    ),
    ("semispan_m = 3.0", "semispan_m = 0", r"^surfaces\[0\]\.semispan_m: 0 is not in \(0, " + INF),
    ("semispan_m = 1.0", "semispan_m = -2", r"^surfaces\[1\]\.semispan_m: -2 is not in \(0, " + INF),
    ("tip_chord_m = 1.0", "tip_chord_m = -0.1", r"^surfaces\[0\]\.tip_chord_m: -0\.1 is not in \[0, " + INF),
    ("le_sweep_deg = 40.0", "le_sweep_deg = 95", r"^surfaces\[1\]\.le_sweep_deg: 95 is not in \[-89, 89\]$"),
    (
        "le_sweep_deg = 30.0",
        "le_sweep_deg = -89.5",
        r"^surfaces\[0\]\.le_sweep_deg: -89\.5 is not in \[-89, 89\]",
    ),
    (
        "le_sweep_deg = 30.0",
        "le_sweep_deg = nan",
        r"^surfaces\[0\]\.le_sweep_deg: nan is not a finite number",
    ),
    ("le_sweep_deg = 30.0", "le_sweep_rad = 0.5",
     r"^surfaces\[0\]\.le_sweep_rad: unknown key; did you mean le_sweep_deg\?"),
    (
        "root_le_m = [0.0, 0.0]",
        "root_le_m = [0.0, -1.0]",
        r"^surfaces\[0\]\.root_le_m\[1\]: -1 is not in \[0, ",
    ),
    ("root_le_m = [0.0, 0.0]", "root_le_m = [0.0]", r"^surfaces\[0\]\.root_le_m: expected 2 numbers, got 1"),
    ('name = "tail"', 'name = "wing"', r"^surfaces\[1\]\.name: 'wing' is already used by surfaces\[0\]"),
    ('name = "tail"', 'name = ""', r"^surfaces\[1\]\.name: must not be empty"),
    ('name = "tail"\n', "", r"^surfaces\[1\]\.name: missing"),
    ('name = "tail"', 'name = "tail"\ncolour = "red"', r"^surfaces\[1\]\.colour: unknown key \(known keys: "),
    (
        "root_le_m = [6.0, 0.0]",
        "root_le_m = [1.0, 0.5]",
        r"^surfaces\[1\]: 'tail' overlaps surfaces\[0\] 'wing' by [0-9.]+ m² in plan view",
    ),
    ("[[surfaces]]" + BASE.split("[[surfaces]]", 1)[1], "", r"^surfaces: missing \(required\)"),
    (None, "[aero]\nchordwise_boxes = 3", r"^aero\.chordwise_boxes: 3 is not in \[4, 2000\]"),
    (None, "[aero]\nchordwise_boxes = 20.5", r"^aero\.chordwise_boxes: expected an integer, got 20\.5"),
    (None, "[aero]\nchordwise_boxes = 20\nbox_chord_m = 0.1", r"^aero\.box_chord_m: give only one of"),
    (None, "[aero]\nbox_chord_m = 0", r"^aero\.box_chord_m: 0 is not in \(0, " + INF),
    (None, "[aero]\ninterference = 1", r"^aero\.interference: expected true or false, got 1"),
    (
        None,
        '[aero]\nconvergence = "aitken"',
        r"^aero\.convergence: 'aitken' is not one of 'richardson', 'none'",
    ),
    (
        None,
        "[aero]\nreduced_frequencies = [0.1, -0.2]",
        r"^aero\.reduced_frequencies\[1\]: -0\.2 is not in \[0, ",
    ),
    (None, "[aero]\nreduced_frequencies = []", r"^aero\.reduced_frequencies: expected at least 1 numbers"),
    (None, "[aero]\nmax_frequency_hz = 0", r"^aero\.max_frequency_hz: 0 is not in \(0, "),
    (
        None,
        "[gusty]\nsigma = 1",
        r"^gusty: unknown section or key \(known sections: aero, controls, flight, ",
    ),
    ("[flight]", "mach = 2.0\n[flight]", r"^mach: unknown section or key \(known sections: "),
    ("[flight]\nmach = 2.0\naltitude_m = 15000.0\n", "flight = 3\n", r"^flight: expected a table, got int"),
    ("[reference]", "[reference]\nchord = 2", r"^reference\.chord: unknown key"),
]


@pytest.mark.parametrize(("old", "new", "pattern"), BAD, ids=[b[2][1:40] for b in BAD])
def test_bad_input_gives_one_line_naming_the_key(old, new, pattern):
    text = BASE + "\n" + new + "\n" if old is None else edit(old, new)
    with pytest.raises(ScenarioError, match=pattern) as info:
        parse(text)
    assert "\n" not in str(info.value)


def test_toml_syntax_error_names_file_and_line():
    with pytest.raises(ScenarioError, match=r"^t\.toml: invalid TOML: .*line 3") as info:
        parse("[flight]\nmach = 2.0\naltitude_m = = 3\n")
    assert "\n" not in str(info.value)


def test_missing_file_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match=r"nope\.toml: cannot read the scenario file"):
        load_scenario(tmp_path / "nope.toml")


def test_not_utf8(tmp_path):
    path = tmp_path / "latin.toml"
    path.write_bytes(b"# caf\xe9\n")
    with pytest.raises(ScenarioError, match=r"latin\.toml: not UTF-8"):
        load_scenario(path)


def test_an_added_section_is_read_lazily_and_finished(monkeypatch):
    # How a new optional section is added: one line in SECTION_READERS pointing to its module's reader.
    module = types.ModuleType("fake_turbulence")

    def read(table):
        return ("sigma", table.take_float("sigma_w_mps", lo=0.0))

    module.read = read
    monkeypatch.setitem(sys.modules, "fake_turbulence", module)
    monkeypatch.setitem(SECTION_READERS, "turbulence", "fake_turbulence:read")
    sc = parse(BASE + "\n[turbulence]\nsigma_w_mps = 1.5\n")
    assert sc.section("turbulence") == ("sigma", 1.5)
    assert sc.section("structure") is None
    with pytest.raises(ScenarioError, match=r"^turbulence\.scale_m: unknown key"):
        parse(BASE + "\n[turbulence]\nsigma_w_mps = 1.5\nscale_m = 3\n")


def test_max_frequency_hz_sets_the_top_of_the_gaf_tables():
    # [aero].max_frequency_hz is where the tables of gaf, psd and the time model end (k = 2π f b_ref/U);
    # without it, BAND_FACTOR × the highest natural frequency (either at least k = 1).
    import numpy as np

    from machgust.aero.gaf import BAND_FACTOR, default_k
    from machgust.pipeline import gafs

    sc = load_scenario(SEED)
    assert sc.aero.max_frequency_hz is None
    fl, b = sc.flight, sc.reference.b_ref_m
    k = default_k(3.0, b, fl.velocity_mps, max_frequency_hz=100.0)
    assert k[-1] == pytest.approx(2 * np.pi * 100.0 * b / fl.velocity_mps, rel=1e-12)
    assert default_k(3.0, b, fl.velocity_mps)[-1] == pytest.approx(
        max(1.0, 2 * np.pi * BAND_FACTOR * 3.0 * b / fl.velocity_mps), rel=1e-12)
    text = SEED.read_text().replace("[aero]\n", "[aero]\nmax_frequency_hz = 100\n", 1)
    assert "max_frequency_hz = 100" in text
    sc100 = parse_scenario(text, name="s", source=str(SEED))
    assert sc100.aero.max_frequency_hz == 100.0
    top = gafs(sc100).gaf.k[-1] * fl.velocity_mps / (2 * np.pi * b)
    assert top == pytest.approx(100.0, rel=1e-12)
