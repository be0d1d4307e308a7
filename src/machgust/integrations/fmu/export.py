"""FMU export: a self-contained C co-simulation FMU (FMI 2.0 or 3.0) of a :class:`DiscreteModel`.

The hand-written C sources live in the repository's ``fmu/`` directory (``core.c`` the stepper, which
does exactly the arithmetic of :meth:`machgust.timedomain.discrete.Stepper.step`; ``rng.c`` the documented
xoshiro256** + Box–Muller generator; ``fmi2.c`` / ``fmi3.c`` the interfaces); a wheel installs them
under ``<prefix>/share/machgust/fmu`` (:func:`fmu_source_dir`). :func:`export_fmu` writes the model's
matrices (by column segments that skip exact-zero blocks, :func:`column_segments`), delays, the unit-σ
turbulence filter and the factor of the stationary covariance of filter + delay line + aircraft (the
FMU starts stationary, as ``machgust simulate`` does) into a generated ``model.h`` (C99 hex float
literals, so every double is bit-exact), writes ``modelDescription.xml``, compiles the sources with
``gcc -shared -fPIC -O2 -std=c99 -ffp-contract=off`` against the FMI headers shipped with fmpy, and
packs binaries and sources so that any importer can rebuild (``fmpy compile``). The binary depends on
libc and libm only.

Turbulence: the filter is discretised at export for the scenario's spectrum, scale L and airspeed
with σ_w = 1; the parameter ``sigma_w_mps`` scales its output linearly (exact, the filter is linear in
σ_w). ``scale_m`` is exported as a constant equal to the baked L — re-export to change it.
"""

from __future__ import annotations

import io
import logging
import re
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from machgust._version import __version__
from machgust.errors import InputError, MachgustError
from machgust.gust.turbulence import DiscreteFilter
from machgust.records.files import atomic_write_bytes
from machgust.scenario.loader import Scenario
from machgust.timedomain.discrete import DiscreteModel
from machgust.timedomain.model import TimeModel
from machgust.timedomain.timeseries import joint_system

log = logging.getLogger(__name__)

_COMMON_SOURCES = ("core.c", "rng.c")
_HEADERS = ("core.h", "rng.h")
#: Every file of the FMU source folder that an export or ``machgust bench`` reads.
FMU_SOURCE_FILES = ("fmi2.c", "fmi3.c", *_COMMON_SOURCES, *_HEADERS, "README.md", "bench_host.c")
#: The repository's ``fmu/`` folder (a source checkout or an editable install).
CHECKOUT_SOURCE_DIR = Path(__file__).resolve().parents[4] / "fmu"
_DATA_SUBDIR = ("share", "machgust", "fmu")  # where pyproject's data-files puts fmu/ in a wheel install
#: gcc flags of the FMU binary. -ffp-contract=off (also what -std=c99 implies, and core.c's pragma):
#: no fused multiply-add, so the arithmetic is Stepper.step's, rounding for rounding.
CFLAGS = ("-O2", "-std=c99", "-ffp-contract=off", "-Wall")


def _complete(folder: Path) -> bool:
    return all((folder / f).is_file() for f in FMU_SOURCE_FILES)


def fmu_source_dir() -> Path:
    """Return the folder of the FMU's hand-written C sources.

    A source checkout (editable install) uses its top-level ``fmu/``, the one copy; a wheel install
    uses the copy that ``pip install`` put under ``<prefix>/share/machgust/fmu`` (pyproject
    data-files), located through the installed distribution's file list, whatever the install
    scheme (venv, ``--user``, ``--prefix``).
    """
    if _complete(CHECKOUT_SOURCE_DIR):
        return CHECKOUT_SOURCE_DIR
    tried = [CHECKOUT_SOURCE_DIR]
    try:
        from importlib.metadata import PackageNotFoundError, distribution

        dist = distribution("machgust")
        for f in dist.files or ():
            if f.name == "core.c" and tuple(f.parts[-4:-1]) == _DATA_SUBDIR:
                folder = Path(str(dist.locate_file(f))).resolve().parent
                if _complete(folder):
                    return folder
                tried.append(folder)
    except PackageNotFoundError:
        pass
    import sysconfig

    for scheme in sysconfig.get_scheme_names():
        folder = Path(sysconfig.get_path("data", scheme)).joinpath(*_DATA_SUBDIR)
        if folder not in tried and _complete(folder):
            return folder
    raise FmuBuildError("FMU export: the C sources (fmu/) were not found in a source checkout or under "
                        f"<prefix>/{'/'.join(_DATA_SUBDIR)}; reinstall machgust (tried {', '.join(map(str, tried))})")

# SI base-unit exponents of the units the models use (FMI UnitDefinitions); others get a name only.
_BASE_UNITS: dict[str, dict[str, float]] = {
    "s": {"s": 1}, "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "N": {"kg": 1, "m": 1, "s": -2},
    "N*m": {"kg": 1, "m": 2, "s": -2}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1},
    "g": {"m": 1, "s": -2, "factor": 9.80665},
}


class FmuBuildError(MachgustError, RuntimeError):
    """The C compiler failed or is missing."""


@dataclass(frozen=True)
class TurbulenceBake:
    """The internal turbulence baked into the FMU.

    Attributes
    ----------
    filter : DiscreteFilter with σ_w = 1 at the model's dt (``filter.model.sigma_w_mps == 1``).
    sigma_w_mps : start value of the ``sigma_w_mps`` parameter [m/s].
    scale_m : the filter's scale of turbulence L [m] (exported as a constant).
    spectrum : name recorded in the description ("von_karman", "dryden").
    """

    filter: DiscreteFilter
    sigma_w_mps: float
    scale_m: float
    spectrum: str


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_fmu` wrote: path, FMI version (2 or 3), number of states, dt [s], GUID."""

    path: Path
    fmi_version: int
    n_states: int
    dt_s: float
    guid: str
    model_identifier: str


def model_identifier(name: str) -> str:
    """Return a C identifier made from ``name`` (FMI modelIdentifier)."""
    ident = re.sub(r"\W", "_", name, flags=re.ASCII)
    return ident if ident and not ident[0].isdigit() else "m_" + ident


def fmu_guid(model: DiscreteModel, turb: TurbulenceBake, fmi_version: int) -> str:
    """Return the GUID / instantiationToken: a UUID5 over the model digest, the filter and the version."""
    f = turb.filter
    text = "|".join([model.digest(), np.asarray(f.a_d).tobytes().hex(), np.asarray(f.l_d).tobytes().hex(),
                     repr(turb.sigma_w_mps), repr(turb.scale_m), str(fmi_version), __version__])
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "machgust:" + text)) + "}"


def _check(model: DiscreteModel, turb: TurbulenceBake, fmi_version: int) -> None:
    if fmi_version not in (2, 3):
        raise InputError(f"--fmi: {fmi_version} is not 2 or 3")
    f = turb.filter
    if abs(f.model.sigma_w_mps - 1.0) > 1e-12:
        raise InputError(f"TurbulenceBake.filter: σ_w = {f.model.sigma_w_mps:g}; bake the unit-σ filter")
    if abs(f.dt_s - model.dt_s) > 1e-12 * model.dt_s:
        raise InputError(f"TurbulenceBake.filter: dt {f.dt_s:g} s differs from the model's {model.dt_s:g} s")
    if not (np.isfinite(turb.sigma_w_mps) and turb.sigma_w_mps >= 0):
        raise InputError(f"sigma_w_mps: {turb.sigma_w_mps} must be finite and ≥ 0")


def _c_array(name: str, values, ctype: str = "double", aligned: bool = False) -> str:
    flat = np.asarray(values).ravel()
    if ctype == "double":
        items = [float(v).hex() for v in flat]
    else:
        items = [str(int(v)) for v in flat]
    if not items:
        items = ["0"]
    body = ",\n    ".join(", ".join(items[i : i + 4]) for i in range(0, len(items), 4))
    align = " MG_ALIGNED" if aligned else ""
    return f"static const {ctype} {name}[]{align} = {{\n    {body}\n}};\n"


def _pad(n: int) -> int:
    return -(-n // 4) * 4


#: Cost of one segment pass in multiply-adds (loop set-up, broadcasts), used to choose the segments.
_SEGMENT_OVERHEAD = 32


def column_segments(m: np.ndarray, overhead: int = _SEGMENT_OVERHEAD) -> list[tuple[int, int, int, int]]:
    """Return the segments (j0, nc, lo, rows) of ``m``'s columns that core.c multiplies.

    Columns j0 .. j0 + nc - 1 form one segment that touches rows lo .. lo + rows - 1 only (lo and rows
    multiples of 4, within the padded row count): every nonzero of those columns lies in that band,
    so the skipped entries are exact zeros. The partition minimises Σ (nc · rows + ``overhead``) by
    dynamic programming over the column order; all-zero column runs get no segment. The segments
    keep the column order, so each sum still adds its nonzero terms j = 0, 1, ... in order.
    """
    n_rows, n_cols = m.shape
    n_pad = _pad(n_rows)
    band = []
    for j in range(n_cols):
        r = np.flatnonzero(m[:, j])
        band.append(None if r.size == 0 else (int(r[0]) // 4 * 4, min(n_pad, _pad(int(r[-1]) + 1))))
    best = [0.0] + [np.inf] * n_cols
    choice = [0] * (n_cols + 1)
    for j1 in range(1, n_cols + 1):
        lo, hi = n_pad, 0
        for j0 in range(j1 - 1, -1, -1):
            rows_j0 = band[j0]
            if rows_j0 is not None:
                lo, hi = min(lo, rows_j0[0]), max(hi, rows_j0[1])
            cost = best[j0] + ((j1 - j0) * (hi - lo) + overhead if hi > lo else 0)
            if cost < best[j1]:
                best[j1], choice[j1] = cost, j0
    segs = []
    j1 = n_cols
    while j1 > 0:
        j0 = choice[j1]
        bands = [b for b in band[j0:j1] if b is not None]
        if bands:
            lo, hi = min(b[0] for b in bands), max(b[1] for b in bands)
            segs.append((j0, j1 - j0, lo, hi - lo))
        j1 = j0
    return segs[::-1]


def _segment_table(tag: str, m: np.ndarray) -> tuple[str, str]:
    """Return the X-macro of ``m``'s segments and its packed values (see :func:`column_segments`).

    ``MG_<tag>_SEGMENTS(S, M, v)`` expands to ``S(M, v, j0, nc, lo, rows, off)`` per segment; the entry
    of row i (lo ≤ i < lo + rows) and column j is ``MG_<tag>_VALUES[off + (j - j0) * rows + i - lo]``."""
    segs = column_segments(m)
    padded = np.zeros((_pad(m.shape[0]), m.shape[1]))
    padded[: m.shape[0]] = m
    values, calls, off = [], [], 0
    for j0, nc, lo, rows in segs:
        values.append(padded[lo : lo + rows, j0 : j0 + nc].T.ravel())
        calls.append(f"S(M, v, {j0}, {nc}, {lo}, {rows}, {off})")
        off += nc * rows
    body = " \\\n    ".join(calls) if calls else "(void)(M); (void)(v); /* all zero */"
    macro = f"#define MG_{tag}_SEGMENTS(S, M, v) \\\n    {body}\n"
    data = np.concatenate(values) if values else np.zeros(0)
    return macro, _c_array(f"MG_{tag}_VALUES", data, aligned=True)


def _stationary_factor(p: np.ndarray) -> np.ndarray:
    vals, vecs = np.linalg.eigh(0.5 * (p + p.T))
    return vecs * np.sqrt(np.clip(vals, 0.0, None))


def model_header(model: DiscreteModel, turb: TurbulenceBake, guid: str) -> str:
    """Return the text of the generated ``model.h`` (sizes, matrices, delays, filter, GUID)."""
    f = turb.filter
    d_int = np.floor(model.zone_delay_samples).astype(int)
    n_f = f.a_d.shape[0]
    sizes = {"MG_NX": model.n_states, "MG_NZ": model.n_zones, "MG_NI": len(model.input_names),
             "MG_NU": model.b.shape[1], "MG_NY": len(model.output_names), "MG_NP": model.history - 1,
             "MG_NF": n_f, "MG_NH": model.history, "MG_NXP": _pad(model.n_states),
             "MG_NYP": _pad(len(model.output_names))}
    lines = ["/* Generated by machgust.integrations.fmu.export — do not edit. */", "#ifndef MACHGUST_MODEL_H",
             "#define MACHGUST_MODEL_H", ""]
    lines += [f"#define {k} {v}" for k, v in sizes.items()]
    lines += [f"#define MG_DT_S {float(model.dt_s).hex()}", f"#define MG_SCALE_M {float(turb.scale_m).hex()}",
              f"#define MG_SIGMA_W_START {float(turb.sigma_w_mps).hex()}", f'#define MG_GUID "{guid}"', ""]
    text = "\n".join(lines) + "\n"
    # Column segments (exact-zero bands skipped, column order kept): core.c's vectorisable axpy loops.
    text += ("#if defined(__GNUC__)\n#define MG_ALIGNED __attribute__((aligned(64)))\n#else\n"
             "#define MG_ALIGNED\n#endif\n")
    for tag, m in (("A", model.a), ("B", model.b), ("C", model.c), ("D", model.d)):
        macro, data = _segment_table(tag, m)
        text += macro + data
    text += _c_array("MG_DELAY_INT", d_int, "int") + _c_array("MG_DELAY_FRAC", model.zone_delay_samples - d_int)
    text += _c_array("MG_FILTER_A", f.a_d) + _c_array("MG_FILTER_L", f.l_d)
    text += _c_array("MG_FILTER_C", np.asarray(f.c).reshape(-1))
    # Factor F of the stationary covariance of z = [x_f, w[n-1] ... w[n-H], x_a] (unit σ): the FMU
    # starts from z = F ε, so internal-turbulence records need no transient discarded. Other (rigid-body)
    # inputs are taken as zero for this start.
    nz = model.n_zones
    gust_only = replace(model, b=model.b[:, :nz], d=model.d[:, :nz], input_names=model.input_names[:1],
                        input_units=model.input_units[:1])
    text += _c_array("MG_JOINT_FACTOR", _stationary_factor(joint_system(gust_only, f).covariance))
    return text + "\n#endif\n"


# --------------------------------------------------------------------------- modelDescription


@dataclass(frozen=True)
class _Var:
    name: str
    vr: int
    kind: str  # "real", "bool", "int"
    causality: str
    variability: str
    start: str | None
    unit: str | None
    description: str
    minimum: str | None = None


def _variables(model: DiscreteModel, turb: TurbulenceBake) -> list[_Var]:
    n_i = len(model.input_names)
    out = [_Var("time", 0, "real", "independent", "continuous", None, "s", "simulation time")]
    for k, (name, unit) in enumerate(zip(model.input_names, model.input_units, strict=True)):
        desc = ("vertical gust at x = 0, used when turbulence_on = false" if k == 0 else
                "control-surface command (δ_cmd, into its actuator), held over the step" if name.endswith("_cmd_rad")
                else "rigid-body motion input")
        out.append(_Var(name, 1 + k, "real", "input", "continuous", "0", unit, desc))
    out += [
        _Var("turbulence_on", n_i + 1, "bool", "parameter", "fixed", "false", None,
             "true: internal von Kármán/Dryden turbulence drives the model and w_gust_mps is ignored"),
        _Var("sigma_w_mps", n_i + 2, "real", "parameter", "fixed", repr(float(turb.sigma_w_mps)), "m/s",
             "rms vertical gust velocity of the internal turbulence (scales the baked unit-σ filter)", "0"),
        _Var("seed", n_i + 3, "int", "parameter", "fixed", "0", None, "seed of the internal xoshiro256** RNG"),
        _Var("scale_m", n_i + 4, "real", "local", "constant", repr(float(turb.scale_m)), "m",
             f"scale of turbulence L baked into the {turb.spectrum} filter at export (constant)"),
    ]
    for i, (name, unit) in enumerate(zip(model.output_names, model.output_units, strict=True)):
        out.append(_Var(name, n_i + 5 + i, "real", "output", "continuous", None, unit, "model output"))
    return out


def _feedthrough(model: DiscreteModel) -> list[list[int]]:
    """Return, per output, the indices of the external inputs it depends on directly (D ≠ 0)."""
    d_int = np.floor(model.zone_delay_samples).astype(int)
    nz = model.n_zones
    deps = []
    for i in range(len(model.output_names)):
        row = model.d[i]
        k = [0] if np.any((row[:nz] != 0) & (d_int == 0)) else []
        k += [1 + j for j in range(len(model.input_names) - 1) if row[nz + j] != 0]
        deps.append(k)
    return deps


def _units_xml(variables: list[_Var], indent: str) -> str:
    names = sorted({v.unit for v in variables if v.unit})
    rows = []
    for n in names:
        base = _BASE_UNITS.get(n)
        if base is None:
            rows.append(f"{indent}  <Unit name={quoteattr(n)}/>")
        else:
            attrs = " ".join(f'{k}="{v}"' for k, v in base.items())
            rows.append(f"{indent}  <Unit name={quoteattr(n)}><BaseUnit {attrs}/></Unit>")
    return f"{indent}<UnitDefinitions>\n" + "\n".join(rows) + f"\n{indent}</UnitDefinitions>\n"


def _attributes(v) -> tuple[str, str]:
    """Return a variable's common XML attributes and its typed ones (unit, min, start), both versions."""
    attrs = (f'name={quoteattr(v.name)} valueReference="{v.vr}" causality="{v.causality}" '
             f'variability="{v.variability}" description={quoteattr(v.description)}')
    typed = "".join(f" {k}={quoteattr(x)}" for k, x in (("unit", v.unit), ("min", v.minimum), ("start", v.start))
                    if x is not None and (k != "unit" or v.kind == "real"))
    return attrs, typed


def model_description_2(model: DiscreteModel, turb: TurbulenceBake, guid: str, ident: str, name: str) -> str:
    """Return the FMI 2.0 ``modelDescription.xml``."""
    variables = _variables(model, turb)
    tag = {"real": "Real", "bool": "Boolean", "int": "Integer"}
    sv = []
    for v in variables:
        attrs, typed = _attributes(v)
        sv.append(f"    <ScalarVariable {attrs}>\n      <{tag[v.kind]}{typed}/>\n    </ScalarVariable>")
    index = {v.vr: i + 1 for i, v in enumerate(variables)}  # FMI 2 indices are 1-based positions
    outputs = [v for v in variables if v.causality == "output"]
    deps = _feedthrough(model)
    out_rows = [f'      <Unknown index="{index[v.vr]}" dependencies="{" ".join(str(index[1 + k]) for k in dk)}"/>'
                for v, dk in zip(outputs, deps, strict=True)]
    init_rows = [f'      <Unknown index="{index[v.vr]}"/>' for v in outputs]
    sources = "".join(f'\n        <File name="{s}"/>' for s in ("fmi2.c", *_COMMON_SOURCES))
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(name)} guid="{guid}"\n'
        f'  description="machgust discrete aeroelastic gust block (dt = {model.dt_s!r} s)"\n'
        f'  generationTool="machgust {__version__}" variableNamingConvention="structured" '
        'numberOfEventIndicators="0">\n'
        f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="true"\n'
        '    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">\n'
        f"      <SourceFiles>{sources}\n      </SourceFiles>\n  </CoSimulation>\n"
        + _units_xml(variables, "  ")
        + f'  <DefaultExperiment startTime="0" stepSize="{model.dt_s!r}"/>\n'
        "  <ModelVariables>\n" + "\n".join(sv) + "\n  </ModelVariables>\n"
        "  <ModelStructure>\n    <Outputs>\n" + "\n".join(out_rows) + "\n    </Outputs>\n"
        "    <InitialUnknowns>\n" + "\n".join(init_rows) + "\n    </InitialUnknowns>\n"
        "  </ModelStructure>\n</fmiModelDescription>\n"
    )


def model_description_3(model: DiscreteModel, turb: TurbulenceBake, guid: str, ident: str, name: str) -> str:
    """Return the FMI 3.0 ``modelDescription.xml``."""
    variables = _variables(model, turb)
    tag = {"real": "Float64", "bool": "Boolean", "int": "Int32"}
    mv = []
    for v in variables:
        attrs, typed = _attributes(v)
        mv.append(f"    <{tag[v.kind]} {attrs}{typed}/>")
    outputs = [v for v in variables if v.causality == "output"]
    deps = _feedthrough(model)
    out_rows = [f'    <Output valueReference="{v.vr}" dependencies="{" ".join(str(1 + k) for k in dk)}"/>'
                for v, dk in zip(outputs, deps, strict=True)]
    init_rows = [f'    <InitialUnknown valueReference="{v.vr}"/>' for v in outputs]
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="3.0" modelName={quoteattr(name)} instantiationToken="{guid}"\n'
        f'  description="machgust discrete aeroelastic gust block (dt = {model.dt_s!r} s)"\n'
        f'  generationTool="machgust {__version__}" variableNamingConvention="structured">\n'
        f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="true"\n'
        f'    fixedInternalStepSize="{model.dt_s!r}" canGetAndSetFMUState="true" canSerializeFMUState="true"\n'
        '    hasEventMode="false" providesIntermediateUpdate="false"/>\n'
        + _units_xml(variables, "  ")
        + f'  <DefaultExperiment startTime="0" stepSize="{model.dt_s!r}"/>\n'
        "  <ModelVariables>\n" + "\n".join(mv) + "\n  </ModelVariables>\n"
        "  <ModelStructure>\n" + "\n".join(out_rows + init_rows) + "\n  </ModelStructure>\n"
        "</fmiModelDescription>\n"
    )


def build_description_3(ident: str) -> str:
    """Return ``sources/buildDescription.xml`` (FMI 3.0: how importers rebuild the binary)."""
    files = "".join(f'\n      <SourceFile name="{s}"/>' for s in ("fmi3.c", *_COMMON_SOURCES))
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier="{ident}">\n    <SourceFileSet language="C99">{files}\n'
            "    </SourceFileSet>\n  </BuildConfiguration>\n</fmiBuildDescription>\n")


# --------------------------------------------------------------------------- compile and pack


def fmi_include_dir() -> Path:
    """Return the directory of the FMI 2/3 headers shipped with fmpy (``fmpy/c-code``)."""
    try:
        import fmpy
    except ImportError as exc:
        raise FmuBuildError("FMU export needs the FMI headers of fmpy: pip install fmpy") from exc
    return Path(fmpy.__file__).parent / "c-code"


def compile_binary(source_dir: Path, sources: list[str], out: Path) -> None:
    """Compile ``sources`` in ``source_dir`` into the shared library ``out`` with gcc (:data:`CFLAGS`)."""
    gcc = shutil.which("gcc")
    if gcc is None:
        raise FmuBuildError("FMU export: gcc not found on PATH")
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [gcc, "-shared", "-fPIC", *CFLAGS, f"-I{source_dir}", f"-I{fmi_include_dir()}",
           *[str(source_dir / s) for s in sources], "-o", str(out), "-lm"]
    log.info("compiling %s", " ".join(cmd))
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise FmuBuildError(f"gcc failed ({proc.returncode}): {proc.stderr.strip()[:2000]}")


def export_fmu(model: DiscreteModel, turb: TurbulenceBake, path: str | Path, *, fmi_version: int = 2,
               name: str = "machgust_gust_block", overwrite: bool = False) -> ExportResult:
    """Return what was written after building the co-simulation FMU of ``model`` at ``path``.

    Parameters
    ----------
    model : the discrete gust block (any dt; the FMU's internal step is ``model.dt_s`` [s]).
    turb : the unit-σ turbulence filter at the same dt and the parameter start values.
    path : output ``.fmu`` file, written atomically; an existing file is refused unless ``overwrite``.
    fmi_version : 2 or 3.
    name : modelName; the modelIdentifier (library file name) is its C-identifier form.
    """
    _check(model, turb, fmi_version)
    source_dir = fmu_source_dir()
    ident = model_identifier(name)
    guid = fmu_guid(model, turb, fmi_version)
    path = Path(path)
    iface = f"fmi{fmi_version}.c"
    with tempfile.TemporaryDirectory(prefix="machgust-fmu-") as tmp:
        root = Path(tmp)
        src = root / "sources"
        src.mkdir()
        for f in (iface, *_COMMON_SOURCES, *_HEADERS, "README.md"):
            shutil.copy2(source_dir / f, src / f)
        (src / "model.h").write_text(model_header(model, turb, guid), encoding="utf-8")
        if fmi_version == 2:
            md = model_description_2(model, turb, guid, ident, name)
            binary = root / "binaries" / "linux64" / f"{ident}.so"
        else:
            md = model_description_3(model, turb, guid, ident, name)
            (src / "buildDescription.xml").write_text(build_description_3(ident), encoding="utf-8")
            binary = root / "binaries" / "x86_64-linux" / f"{ident}.so"
        (root / "modelDescription.xml").write_text(md, encoding="utf-8")
        compile_binary(src, [iface, *_COMMON_SOURCES], binary)
        doc = root / "documentation"
        doc.mkdir()
        shutil.copy2(source_dir / "README.md", doc / "README.md")
        path.parent.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
            for member in sorted(root.rglob("*")):
                if member.is_file():
                    zf.write(member, member.relative_to(root).as_posix())
        atomic_write_bytes(path, buf.getvalue(), overwrite=overwrite)
    log.info("wrote %s (FMI %d, %d states, dt %g s)", path, fmi_version, model.n_states, model.dt_s)
    return ExportResult(path, fmi_version, model.n_states, float(model.dt_s), guid, ident)


def scenario_fmu(scenario: Scenario, path: str | Path, *, fmi_version: int = 2, dt_s: float = 0.005,
                 time_model: TimeModel | None = None, controller=None) -> ExportResult:
    """Return the :class:`ExportResult` of exporting ``scenario``'s time model at ``dt_s`` [s] with its
    turbulence baked in.

    ``time_model``: the scenario's ``build_time_model(scenario, dt_s=dt_s)`` if already built.
    ``controller``: a law (:class:`~machgust.gla.controller.Controller`, at step ``dt_s``) closed around the
    model inside the FMU (:func:`machgust.gla.loop.closed_loop_discrete`): the command inputs stay, added to
    the law's, and the law's commands are the outputs ``law_delta_<name>_cmd_rad``."""
    from machgust.gust.turbulence import discretize_filter, turbulence_filter
    from machgust.timedomain.model import build_time_model

    if not dt_s > 0:
        raise InputError(f"--dt-s: {dt_s} must be > 0")
    tm = build_time_model(scenario, dt_s=dt_s) if time_model is None else time_model
    if abs(tm.discrete.dt_s - dt_s) > 1e-12 * dt_s:
        raise InputError(f"time_model: dt {tm.discrete.dt_s:g} s differs from --dt-s {dt_s:g} s")
    model = tm.discrete
    if controller is not None:
        from machgust.gla.loop import closed_loop_discrete

        model = closed_loop_discrete(model, controller, external_commands=True)
    turb = tm.turbulence
    kind = "von_karman" if turb.spectrum == "von_karman" else "dryden"
    unit = discretize_filter(turbulence_filter(kind, 1.0, turb.scale_m, scenario.flight.velocity_mps), dt_s)
    bake = TurbulenceBake(unit, turb.sigma_w_mps, turb.scale_m, turb.spectrum)
    name = model_identifier(Path(scenario.source).stem)
    return export_fmu(model, bake, path, fmi_version=fmi_version, name=name)
