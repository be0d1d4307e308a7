"""MCAP run logs: write every run, read them back (also from a killed writer), replay them bit-exactly.

File layout (one ``.mcap`` file per run, MCAP profile ``machgust``, chunks uncompressed or LZ4)
---------------------------------------------------------------------------------------------
The file is written by :class:`machgust.records.mcap_writer.McapWriter` (the framing follows the MCAP
specification; the ``mcap`` package's seeking and streaming readers read it)::

    <magic> Header
    Metadata "machgust"; Schema ×3; Channel ×4          (outside chunks, before any data)
    Chunk, Message Index × (channels in it)            (one per block of ``block_rows`` samples)
    …
    Data End; summary: Schema, Channel, Statistics, Chunk Index, Metadata Index;
    Summary Offset per group; Footer <magic>

- Metadata record ``machgust``: ``format`` (``machgust-run-log/1``),
  ``scenario_text`` (the scenario file's full text), ``scenario_name``, ``scenario_source``,
  ``seed``, ``dt_s`` (``repr`` of the float, exact), ``kind`` (one of :data:`KINDS`),
  ``model_sha256`` (:meth:`DiscreteModel.digest`), ``versions`` (JSON: machgust,
  numpy, scipy, mcap, python), ``columns`` (JSON list of the float64 block columns),
  ``input_names``/``output_names``/``output_units`` (JSON), ``samples`` (planned total),
  ``x0`` and ``w_history`` (hex of the little-endian float64 initial state and gust delay line,
  oldest first), ``segment_starts`` (JSON: sample indices where the model restarts from rest, one
  per 1-cos gust of a sweep), ``json_every`` and ``extra`` (JSON: caller's metadata, e.g. ``rms_psd``).
- JSON channels Foxglove plots (schema encoding ``jsonschema``, message encoding ``json``, each message
  ``{"timestamp": {"sec", "nsec"}, <name>: value, …}``, ``log_time`` = ``publish_time`` = run time in
  ns from 0, ``sequence`` = sample index): ``/gust`` (the external inputs, ``w_gust_mps`` first),
  ``/outputs`` (the loads and accelerations: every output not starting with ``q_``) and ``/modal``
  (the ``q_*`` modal coordinates). They carry every ``json_every``-th sample (1 = all). Their fields
  have a fixed width (``sec`` and ``nsec`` right-aligned with spaces); values are for display:
  **rounded to 9 significant digits** (``' 1.23456789e+002'``: within half a unit of the 9th digit,
  relative error ≤ 5e-9, enough to restore a float32). The exact numbers are in the float64 blocks.
- Channel ``/machgust/f64`` (message encoding ``machgust-f64``, no schema): the exact data, every
  sample. One message per block of rows: 16-byte header ``<QQ`` (index of the first sample, number of
  rows) followed by the rows, float64 little-endian, C order, columns ``["t_s", *inputs, *outputs]``;
  ``log_time`` = time of the block's first sample, ``sequence`` = block number.

Each chunk holds one block: first its float64 message, then the block's JSON messages in time order
(``/gust``, ``/outputs``, ``/modal`` at each logged sample), so the file is in log_time order (for a
record whose t rises, as every run's does). A chunk and its message indexes are handed to the
operating system in one call (``os.writev``) before the next chunk, so a writer killed with SIGKILL
leaves a file whose complete chunks read back; :func:`read_run_log` says how many samples it
recovered. Each chunk carries the CRC-32 of its records, and the Data End the CRC-32 of every byte
before it (its ``data_section_crc``), so damage outside the chunks (metadata, message indexes) is
found too, by :func:`read_run_log` and by the ``mcap`` package's streaming reader with
``validate_crcs=True``. The file is not fsync'ed unless asked
(``durable=True``): a killed writer loses nothing the operating system already has, and an OS
crash at worst the last seconds of a run that its scenario text and seed reproduce; the fsync cost
about a quarter of the logging time of a 600-s run.

Reading (:func:`read_run_log`) walks the records itself (:func:`machgust.records.mcap_writer.scan`), checks
each chunk's CRC and the data-section CRC, and takes only the float64 blocks; it reads older logs,
whose data-section CRC is 0 ("not available"), and logs written with the ``mcap`` package's
``Writer`` too.

Replay (:func:`replay`) rebuilds the model from the logged scenario text and dt, compares its digest
with the logged one, and repeats the original arithmetic on the logged inputs: a turbulence run is
``simulate_gust_record(model, w, x0, w_history, other)`` exactly as
:func:`machgust.timedomain.timeseries.simulate_turbulence` computes it; a gust run is ``Stepper(model).run(w)``
per segment (from rest; the first segment after ``Stepper.reset(x0, w_history)`` if those are nonzero).
"""

from __future__ import annotations

import functools
import json
import logging
import os
import struct
import sys
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from machgust.errors import InputError, MachgustError
from machgust.records.mcap_writer import (
    MAGIC,
    MESSAGE_HEADER,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_MESSAGE,
    OP_METADATA,
    Damaged,
    JsonChannel,
    McapWriter,
    RowLayout,
    Truncated,
    chunk_records,
    read_string,
    read_string_map,
    scan,
)
from machgust.timedomain.discrete import DiscreteModel, Stepper
from machgust.timedomain.gust_batch import simulate_gust_record
from machgust.timedomain.timeseries import Record

log = logging.getLogger(__name__)

FORMAT = "machgust-run-log/1"
METADATA_NAME = "machgust"
BLOCK_TOPIC = "/machgust/f64"
BLOCK_ENCODING = "machgust-f64"
KINDS = ("turbulence", "discrete-gust", "gust-csv", "control-csv", "cosim")
_HEADER = struct.Struct("<QQ")


@dataclass(frozen=True)
class RunLog:
    """A run log read back.

    Attributes
    ----------
    metadata : dict of str → str, the ``machgust`` metadata record as written.
    t : float (n,) [s]; inputs : name → float (n,); outputs : name → float (n,) (every sample).
    samples : n, the samples read; planned : the samples the writer meant to write.
    recovered : True when the file was not closed properly (killed writer) and was read up to its
        last complete chunk; message : what the reader found, for the user.
    """

    metadata: dict[str, str]
    t: np.ndarray
    inputs: dict[str, np.ndarray]
    outputs: dict[str, np.ndarray]
    samples: int
    planned: int
    recovered: bool
    message: str

    @property
    def dt_s(self) -> float:
        return float(self.metadata["dt_s"])

    @property
    def kind(self) -> str:
        return self.metadata["kind"]

    @property
    def seed(self) -> int | None:
        s = self.metadata.get("seed", "")
        return None if s in ("", "None") else int(s)

    @property
    def extra(self) -> dict[str, Any]:
        return json.loads(self.metadata.get("extra", "{}"))

    def array(self, key: str) -> np.ndarray:
        """Return the float64 vector logged in metadata ``key`` (``x0``, ``w_history``)."""
        return np.frombuffer(bytes.fromhex(self.metadata[key]), "<f8").astype(float)


def package_versions() -> dict[str, str]:
    """Return the versions of the packages a run's numbers depend on (looked up once per process)."""
    return dict(_package_versions())


@functools.cache
def _package_versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": sys.version.split()[0]}
    for name in ("machgust", "numpy", "scipy", "mcap"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "unknown"
    return out


def _hex(a: np.ndarray) -> str:
    return np.ascontiguousarray(a, "<f8").tobytes().hex()


def _schema(title: str, names: Sequence[str]) -> bytes:
    ts = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
    props = {"timestamp": ts} | {n: {"type": "number"} for n in names}
    return json.dumps({"title": title, "type": "object", "properties": props}).encode()


def write_run_log(path: str | os.PathLike[str], *, scenario_text: str, scenario_name: str, seed: int | None,
                  dt_s: float, model: DiscreteModel, record: Record, inputs: Mapping[str, np.ndarray],
                  kind: str, extra_metadata: Mapping[str, Any] | None = None, scenario_source: str = "",
                  x0: np.ndarray | None = None, w_history: np.ndarray | None = None,
                  segment_starts: Sequence[int] = (0,), json_every: int = 1, block_rows: int = 4000,
                  compression: str = "none", durable: bool = False) -> Path:
    """Write a run log (see the module docstring) to the new file ``path`` and return the path.

    Parameters
    ----------
    record : the run, t (n,) [s], w (n,) [m/s], y (n, n_y) in ``model.output_names`` order.
    inputs : external inputs by ``model.input_names`` name, each (n,); missing ones are logged as 0.
    x0 : (n_x,) state at t = 0 and w_history : (model.history,) gusts before t = 0, oldest first
        (zeros if None; a turbulence run's come from :func:`turbulence_start`).
    segment_starts : samples where the model restarts from rest (gust sweeps); starts with 0.
    json_every : decimation of the JSON channels (the float64 blocks keep every sample).
    block_rows : samples per chunk (the unit of crash recovery).
    compression : ``"none"`` (the default: fastest) or ``"lz4"`` (LZ4 frames, about half the size).
    durable : fsync the file when complete (survives an operating-system crash, not only a killed run).

    Raises
    ------
    InputError
        On inconsistent shapes, non-finite values, an unknown kind, or an existing ``path``.
    """
    target = Path(path)
    y = np.asarray(record.y, float)
    n = y.shape[0]
    if kind not in KINDS:
        raise InputError(f"kind: {kind!r} is not one of {', '.join(KINDS)}")
    if y.shape != (n, len(model.output_names)) or np.shape(record.t) != (n,):
        raise InputError(f"record: y {y.shape} and t {np.shape(record.t)} do not match "
                         f"{len(model.output_names)} outputs")
    unknown = set(inputs) - set(model.input_names)
    if unknown:
        raise InputError(f"inputs: {sorted(unknown)} are not inputs of the model {model.input_names}")
    data = np.empty((n, 1 + len(model.input_names) + y.shape[1]), "<f8")  # C order: the float64 blocks
    data[:, 0] = record.t
    for j, nm in enumerate(model.input_names):
        data[:, 1 + j] = np.asarray(inputs.get(nm, np.zeros(n)), float).reshape(n)
    data[:, 1 + len(model.input_names) :] = y
    if not np.isfinite(data).all():
        raise InputError(f"{target}: the record holds NaN or inf; a run log takes finite values only")
    if n and data[:, 0].min() < 0:
        raise InputError(f"record: t reaches {data[:, 0].min()} s; a run log's times are ≥ 0 (MCAP log_time is "
                         "unsigned)")
    if json_every < 1 or block_rows < 1:
        raise InputError(f"json_every {json_every} and block_rows {block_rows} must be ≥ 1")
    x0 = np.zeros(model.n_states) if x0 is None else np.asarray(x0, float)
    w_history = np.zeros(model.history) if w_history is None else np.asarray(w_history, float)
    if x0.shape != (model.n_states,) or w_history.shape != (model.history,):
        raise InputError(f"x0 must have {model.n_states} and w_history {model.history} entries")
    starts = [int(s) for s in segment_starts]
    if not starts or starts[0] != 0 or sorted(set(starts)) != starts or starts[-1] >= max(n, 1):
        raise InputError(f"segment_starts: {starts} must rise strictly from 0 and stay below {n}")
    if compression not in ("none", "lz4"):
        raise InputError(f"compression: {compression!r} is not 'none' or 'lz4'")

    versions = package_versions()
    columns = ["t_s", *model.input_names, *model.output_names]
    meta = {
        "format": FORMAT, "scenario_name": scenario_name, "scenario_source": scenario_source,
        "scenario_text": scenario_text, "seed": "" if seed is None else str(int(seed)), "dt_s": repr(float(dt_s)),
        "kind": kind, "model_sha256": model.digest(), "versions": json.dumps(versions),
        "columns": json.dumps(columns), "input_names": json.dumps(list(model.input_names)),
        "output_names": json.dumps(list(model.output_names)),
        "output_units": json.dumps(list(model.output_units)), "samples": str(n), "x0": _hex(x0),
        "w_history": _hex(w_history), "segment_starts": json.dumps(starts), "json_every": str(json_every),
        "extra": json.dumps(dict(extra_metadata or {})),
    }
    modal = [i for i, nm in enumerate(model.output_names) if nm.startswith("q_")]
    loads = [i for i, nm in enumerate(model.output_names) if not nm.startswith("q_")]
    n_in = len(model.input_names)
    groups = [("/gust", "machgust.Gust", list(range(1, 1 + n_in))),
              ("/outputs", "machgust.Outputs", [1 + n_in + i for i in loads]),
              ("/modal", "machgust.Modal", [1 + n_in + i for i in modal])]
    t_ns = np.rint(data[:, 0] * 1e9).astype(np.int64)
    try:
        fh = open(target, "xb", buffering=0)  # noqa: SIM115  (closed below; a log is never written over)
    except FileExistsError:
        raise InputError(f"{target}: already exists; not overwriting it") from None
    except OSError as exc:
        raise InputError(f"{target}: cannot write: {exc.strerror or exc}") from None
    with fh:
        fd = fh.fileno()
        w = McapWriter(fd, profile="machgust", library=f"machgust {versions['machgust']}", compression=compression)
        w.add_metadata(METADATA_NAME, meta)
        chans = []
        for topic, title, cols in groups:
            if cols:
                names = tuple(columns[c] for c in cols)
                sid = w.add_schema(title, "jsonschema", _schema(title, names))
                chans.append(JsonChannel(w.add_channel(topic, "json", sid), names, tuple(cols)))
        block_id = w.add_channel(BLOCK_TOPIC, BLOCK_ENCODING, 0,
                                 {"columns": meta["columns"], "layout": "<QQ header, <f8 rows"})
        layout = RowLayout(chans, sec_width=len(str(int(t_ns.max()) // 1_000_000_000)) if n else 1)
        pick_all = np.arange(0, n, json_every)
        # JSON rows are built for many blocks at once (numpy works best on long arrays), then
        # written chunk by chunk: one chunk per block.
        batch = block_rows * max(1, (1 << 16) * json_every // block_rows)
        for b0 in range(0, n, batch):
            b1 = min(n, b0 + batch)
            k_lo, k_hi = np.searchsorted(pick_all, [b0, b1])
            pick = pick_all[k_lo:k_hi]
            rows = layout.rows(pick, t_ns[pick], data[pick]) if chans else None
            for i0 in range(b0, b1, block_rows):
                i1 = min(n, i0 + block_rows)
                k0, k1 = np.searchsorted(pick, [i0, i1])
                head = MESSAGE_HEADER.pack(OP_MESSAGE, 22 + _HEADER.size + (i1 - i0) * data.shape[1] * 8, block_id,
                                           i0 // block_rows, int(t_ns[i0]), int(t_ns[i0])) + _HEADER.pack(i0, i1 - i0)
                records = [head, data[i0:i1]]
                index = [(block_id, t_ns[i0 : i0 + 1], np.zeros(1, np.int64))]
                if k1 > k0 and rows is not None:  # rows is None without JSON channels
                    base = len(head) + data[i0:i1].nbytes
                    records.append(rows[k0:k1])
                    row_at = base + np.arange(k1 - k0, dtype=np.int64) * layout.width
                    index += [(ch.channel_id, t_ns[pick[k0:k1]], row_at + off)
                              for ch, off in zip(chans, layout.offsets, strict=True)]
                w.write_chunk(records, index)
        w.finish()
        if durable:
            os.fsync(fd)
    return target


# --------------------------------------------------------------------------- reading


@dataclass
class _ReadState:
    meta: dict[str, str] | None = None
    block_channel: int | None = None
    n_col: int = 0
    blocks: list[np.ndarray] = field(default_factory=list)
    next_row: int = 0
    finished: bool = False

    def message(self, buf: memoryview, body: int, end: int) -> None:
        (channel,) = struct.unpack_from("<H", buf, body)
        if channel != self.block_channel or self.meta is None:
            return
        i0, rows = _HEADER.unpack_from(buf, body + 22)
        arr = np.frombuffer(buf[body + 22 + _HEADER.size : end], "<f8")
        if i0 != self.next_row or arr.size != rows * self.n_col:
            raise Damaged(f"block at sample {i0} of {rows} rows does not follow sample {self.next_row}")
        self.blocks.append(arr.reshape(rows, self.n_col))
        self.next_row += rows

    def channel(self, buf: memoryview, body: int) -> None:
        cid, _ = struct.unpack_from("<HH", buf, body)
        topic, _ = read_string(buf, body + 4)
        if topic == BLOCK_TOPIC:
            self.block_channel = cid


def _read_records(buf: memoryview, st: _ReadState) -> None:
    """Read the records after the magic into ``st``; raise Truncated at a cut, Damaged at damage."""
    for op, body, end in scan(buf, 8, len(buf), top=True):
        if op == OP_MESSAGE:
            st.message(buf, body, end)
        elif op == OP_CHUNK:
            inner = chunk_records(buf, body, end)
            for iop, ib, ie in scan(inner, 0, len(inner), top=False):
                if iop == OP_MESSAGE:
                    st.message(inner, ib, ie)
                elif iop == OP_CHANNEL:
                    st.channel(inner, ib)
        elif op == OP_CHANNEL:
            st.channel(buf, body)
        elif op == OP_METADATA:
            name, q = read_string(buf, body)
            if name == METADATA_NAME:
                st.meta = read_string_map(buf, q)
                st.n_col = len(json.loads(st.meta.get("columns", "[]")))
        elif op == OP_DATA_END:
            (crc,) = struct.unpack_from("<I", buf, body)
            if crc and zlib.crc32(buf[: body - 9]) != crc:
                raise Damaged("the CRC-32 of the data section does not match its Data End record")
        elif op == OP_FOOTER:
            st.finished = True
            return
    raise Truncated("the file ends before its footer")


def read_run_log(path: str | os.PathLike[str], *, allow_corrupt: bool = False) -> RunLog:
    """Return the run log at ``path``, everything up to its last complete chunk.

    A file cut short (writer killed) reads back with ``recovered=True``. A file damaged elsewhere
    (bad CRC, garbage) raises, unless ``allow_corrupt``, in which case the samples before the damage
    are returned with ``recovered=True``.

    Raises
    ------
    InputError
        If the file is missing, not a machgust MCAP log, or damaged; the message says how many
        samples (and seconds) before the damage are readable.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise InputError(f"{p}: cannot read the run log: {exc.strerror or exc}") from None
    buf = memoryview(raw)
    state = _ReadState()
    problem = None
    try:
        if bytes(buf[:8]) != MAGIC:
            raise (Truncated if MAGIC.startswith(bytes(buf[:8])) else Damaged)("no MCAP magic at the start")
        _read_records(buf, state)
    except Truncated:
        pass  # a writer stopped mid-record: everything before that record is good
    except (Damaged, struct.error, UnicodeDecodeError, ValueError, KeyError) as exc:
        problem = f"{type(exc).__name__}: {exc}"
    meta, blocks, next_row, finished = state.meta, state.blocks, state.next_row, state.finished
    if meta is None or meta.get("format") != FORMAT:
        why = problem or "no 'machgust' metadata record"
        raise InputError(f"{p}: not a readable machgust run log ({why}); 0 samples recovered")
    cols = json.loads(meta["columns"])
    data = np.concatenate(blocks) if blocks else np.zeros((0, len(cols)))
    planned = int(meta["samples"])
    dt = float(meta["dt_s"])
    got = f"{next_row} of {planned} samples ({next_row * dt:.6g} s of {planned * dt:.6g} s)"
    if problem is not None and not allow_corrupt:
        raise InputError(f"{p}: damaged run log ({problem}); {got} before the damage are readable "
                         "(read_run_log(..., allow_corrupt=True) returns them)")
    recovered = problem is not None or not finished
    message = (f"{got} read" if not recovered else
               f"{'damaged' if problem else 'incomplete (writer stopped early)'} log: recovered {got}")
    n_in = len(json.loads(meta["input_names"]))
    return RunLog(meta, data[:, 0].copy(), {nm: data[:, 1 + i].copy() for i, nm in enumerate(cols[1 : 1 + n_in])},
                  {nm: data[:, 1 + n_in + i].copy() for i, nm in enumerate(cols[1 + n_in :])},
                  next_row, planned, recovered, message)


# --------------------------------------------------------------------------- replay


def rerun(log: RunLog, model: DiscreteModel) -> np.ndarray:
    """Return the outputs, float (n, n_y), of ``model`` on the logged inputs, repeating the original
    run's arithmetic (see the module docstring)."""
    n = log.samples
    w = log.inputs["w_gust_mps"]
    other_names = list(model.input_names[1:])
    other = np.column_stack([log.inputs[nm] for nm in other_names]) if other_names else None
    if log.kind == "turbulence":
        return simulate_gust_record(model, w, log.array("x0"), log.array("w_history"), other)[0]
    starts = [s for s in json.loads(log.metadata["segment_starts"]) if s < n] + [n]
    parts = []
    for k, (a, b) in enumerate(zip(starts[:-1], starts[1:], strict=True)):
        stepper = Stepper(model)
        if k == 0 and (log.array("x0").any() or log.array("w_history").any()):
            stepper.reset(log.array("x0"), log.array("w_history"))  # a gust run started off rest
        parts.append(stepper.run(w[a:b], None if other is None else other[a:b]))
    return np.concatenate(parts) if parts else np.zeros((0, len(model.output_names)))


def compare(log: RunLog, y: np.ndarray, names: Sequence[str]) -> dict[str, Any]:
    """Return max |y − logged| and the first differing (channel, time), bitwise, over the log."""
    logged = np.column_stack([log.outputs[nm] for nm in names]) if names else np.zeros((log.samples, 0))
    diff = np.abs(y - logged)
    same = y.view(np.uint64) == logged.view(np.uint64)
    first = None
    if not same.all():
        k, j = np.argwhere(~same)[0]
        first = {"channel": names[j], "t_s": float(log.t[k])}
    return {"max_abs_error": float(np.nanmax(diff)) if diff.size else 0.0, "identical": bool(same.all()),
            "first_difference": first}


def replay(path: str | os.PathLike[str], model: DiscreteModel | None = None) -> dict[str, Any]:
    """Return the replay of a run log: rebuild the model from the LOGGED scenario text and dt (or use
    ``model``), re-run it on the logged inputs and compare with the logged outputs bit for bit.

    Returns ``{"samples", "max_abs_error", "identical", "scenario", "seed", "kind",
    "first_difference": None | {"channel", "t_s"}, "model_identical", "model_sha256_logged",
    "model_sha256_rebuilt", "recovered", "log", "problem": None | str}``.
    """
    from machgust.scenario.loader import parse_scenario
    from machgust.timedomain.model import build_time_model

    lg = read_run_log(path)
    md = lg.metadata
    result: dict[str, Any] = {
        "log": str(path), "scenario": md["scenario_name"], "seed": lg.seed, "kind": lg.kind, "dt_s": lg.dt_s,
        "samples": lg.samples, "planned_samples": lg.planned, "recovered": lg.recovered,
        "model_sha256_logged": md["model_sha256"], "model_sha256_rebuilt": None, "model_identical": False,
        "max_abs_error": None, "identical": False, "first_difference": None, "problem": None,
    }
    if model is None:
        opts = lg.extra.get("build_time_model", {})
        try:
            sc = parse_scenario(md["scenario_text"], name=md["scenario_name"],
                                source=md.get("scenario_source") or f"{path}:scenario_text")
            model = build_time_model(sc, dt_s=lg.dt_s, reuse=False, **opts).discrete
        except MachgustError as exc:
            result["problem"] = f"model no longer builds from the logged scenario: {exc}"
            return result
    result["model_sha256_rebuilt"] = model.digest()
    result["model_identical"] = model.digest() == md["model_sha256"]
    if not result["model_identical"]:
        result["problem"] = "model no longer builds identically (state-space digest differs from the logged one)"
    names = list(model.output_names)
    if names != json.loads(md["output_names"]) or list(model.input_names) != json.loads(md["input_names"]):
        result["problem"] = "model no longer builds identically (its inputs or outputs differ from the log's)"
        return result
    result.update(compare(lg, rerun(lg, model), names))
    return result




LOG_JSON_EVERY = 10
"""The Foxglove JSON channels carry every 10th sample (20 Hz at dt = 5 ms); the float64 blocks of the
log carry every sample bit for bit (what replay uses)."""
