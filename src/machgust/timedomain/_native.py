"""The compiled batch recursion behind :func:`machgust.timedomain.discrete.simulate_lti`.

``timedomain/lti.c`` is compiled with gcc into a per-user cache folder on first use
(``$MACHGUST_CACHE``, else ``$XDG_CACHE_HOME/machgust``, else ``~/.cache/machgust``), named by a hash
of its source and flags, written atomically. Without gcc (or ``MACHGUST_NO_NATIVE=1``) the numpy loop
is used instead; :func:`backend` says which.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

_FLAGS = ["-O3", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math"]
_SOURCE = Path(__file__).with_name("lti.c")
_lib: ctypes.CDLL | None = None
_tried = False


def _cache_dir() -> Path:
    if os.environ.get("MACHGUST_CACHE"):
        return Path(os.environ["MACHGUST_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "machgust"


def build_cached(source: Path, target_name: str, flags: list[str], *, tag_extra: bytes = b"",
                 gcc_args: tuple[str, ...] = ()) -> Path:
    """Return the path of ``source`` compiled with gcc into the cache folder (see the module docstring).

    The file is ``<cache>/<stem>-<hash>/<target_name>``, the hash over the source, ``flags`` and
    ``tag_extra``; it is compiled only when missing, into a temporary file moved into place (atomic).
    Without a writable cache folder: a private one under the temp folder.

    Raises
    ------
    OSError, subprocess.SubprocessError
        When the folder cannot be made or gcc fails.
    """
    src = source.read_bytes()
    tag = hashlib.sha256(src + " ".join(flags).encode() + tag_extra).hexdigest()[:16]
    folder = f"{source.stem}-{tag}"
    target = _cache_dir() / folder / target_name
    if not target.exists():
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
        except OSError:
            target = Path(tempfile.gettempdir()) / f"machgust-{os.getuid()}" / folder / target_name
            target.parent.mkdir(parents=True, exist_ok=True)
    if not target.exists():
        with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
            out = Path(tmp) / target_name
            subprocess.run(["gcc", *flags, *gcc_args, "-o", str(out), str(source)], check=True, capture_output=True,
                           timeout=120)
            os.replace(out, target)
    return target


def _load() -> ctypes.CDLL | None:
    global _lib, _tried
    if _tried:
        return _lib
    _tried = True
    if os.environ.get("MACHGUST_NO_NATIVE") == "1":
        return None
    try:
        target = build_cached(_SOURCE, "lti.so", _FLAGS)
        lib = ctypes.CDLL(str(target))
        dp = ctypes.POINTER(ctypes.c_double)
        lng = ctypes.c_long
        lib.mg_lti_y.argtypes = [lng, lng, lng, lng, dp, dp, dp, dp, dp, dp, dp, dp]
        lib.mg_lti_y.restype = None
        lp = ctypes.POINTER(ctypes.c_long)
        lib.mg_step.argtypes = [lng, lng, lng, lng, lng, dp, dp, dp, dp, lp, dp, ctypes.c_double, dp, dp, dp, dp,
                                dp, dp]
        lib.mg_step.restype = None
        lib.mg_modal_states.argtypes = [lng, lng, lng, *([dp] * 6)]
        lib.mg_modal_states.restype = None
        _lib = lib
    except (OSError, subprocess.SubprocessError) as exc:
        log.warning("compiled batch recursion unavailable (%s); using numpy", exc)
        _lib = None
    return _lib


def backend() -> str:
    """Return ``"c"`` when the compiled recursion is in use, else ``"numpy"``."""
    return "c" if _load() is not None else "numpy"


def lti_outputs(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, u: np.ndarray,
                x: np.ndarray) -> np.ndarray | None:
    """Return y (n, n_y) of y[k] = C x + D u[k], x ← A x + B u[k] without storing the states,
    updating ``x`` in place to x[n]; None when the compiled loop is unavailable."""
    lib = _load()
    if lib is None:
        return None
    n, nu = u.shape
    nx, ny = a.shape[0], c.shape[0]
    at, bt, ct, dtr = (np.ascontiguousarray(m.T, dtype=float) for m in (a, b, c, d))
    u = np.ascontiguousarray(u, dtype=float)
    y = np.empty((n, ny))
    work = np.empty(nx)
    dp = ctypes.POINTER(ctypes.c_double)
    lib.mg_lti_y(n, nx, nu, ny, at.ctypes.data_as(dp), bt.ctypes.data_as(dp), ct.ctypes.data_as(dp),
                 dtr.ctypes.data_as(dp), u.ctypes.data_as(dp), y.ctypes.data_as(dp), x.ctypes.data_as(dp),
                 work.ctypes.data_as(dp))
    return y


#: Steps per block of :func:`modal_outputs`: its input and output products are BLAS matrix products over
#: a block (the block's arrays stay within a few MB).
MODAL_BLOCK = 4096


def modal_outputs(form, u: np.ndarray, state: np.ndarray) -> np.ndarray | None:
    """Return y (n, n_y) of a :class:`machgust.timedomain.discrete.ModalForm` driven by u (n, n_u), updating its
    state [r, Re z, Im z] (float, contiguous) in place; None when the compiled loop is unavailable.

    Block by block: B u and D u of the block's steps as one matrix product each, the diagonal recursion in
    C (storing the block's modal states), then C s as one product; the products on one BLAS thread, so
    the bits do not depend on the thread count."""
    from machgust.timedomain._blas import single_blas_thread

    lib = _load()
    if lib is None:
        return None
    u = np.ascontiguousarray(u, dtype=float)
    n, _ = u.shape
    nr, npairs, ny = form.lam_real.size, form.lam_pair.size, form.d.shape[0]
    y = np.empty((n, ny))
    lam = [np.ascontiguousarray(a, dtype=float) for a in (form.lam_real, form.lam_pair.real, form.lam_pair.imag)]
    bt, ct, dt = (np.ascontiguousarray(m.T, dtype=float) for m in (form.b, form.c, form.d))
    dp = ctypes.POINTER(ctypes.c_double)
    block = min(MODAL_BLOCK, max(n, 1))
    sout = np.empty((block, state.size))
    with single_blas_thread():
        for lo in range(0, n, block):
            uk = u[lo : lo + block]
            m = uk.shape[0]
            bu = np.ascontiguousarray(uk @ bt)
            lib.mg_modal_states(m, nr, npairs, *(a.ctypes.data_as(dp) for a in (*lam, bu, sout, state)))
            np.matmul(sout[:m], ct, out=y[lo : lo + m])
            y[lo : lo + m] += uk @ dt
    return y


class CompiledStepper:
    """A :class:`machgust.timedomain.discrete.Stepper` whose ``step`` runs in C (for co-simulation loops);
    same interface for ``step``/``state``; None from :func:`compiled_stepper` without a compiler."""

    def __init__(self, lib, model):
        self.model = model
        self._lib = lib
        self._at, self._bt, self._ct, self._dt = (np.ascontiguousarray(m.T) for m in (model.a, model.b, model.c,
                                                                                     model.d))
        d = np.floor(model.zone_delay_samples).astype(int)
        self._i0 = np.ascontiguousarray(model.history - 1 - d, dtype=np.int64)
        self._f = np.ascontiguousarray(model.zone_delay_samples - d)
        self._x = np.zeros(model.n_states)
        self._hist = np.zeros(model.history)
        self._u = np.zeros(model.b.shape[1])
        self._work = np.zeros(model.n_states)
        self._y = np.zeros(model.c.shape[0])
        self._no = len(model.input_names) - 1
        self._other = np.zeros(max(self._no, 1))
        dp = ctypes.POINTER(ctypes.c_double)
        ptr = lambda a: a.ctypes.data_as(dp)  # noqa: E731
        lp = ctypes.POINTER(ctypes.c_long)
        self._args = (model.n_states, model.n_zones, self._no, self._y.size, self._hist.size, ptr(self._at),
                      ptr(self._bt), ptr(self._ct), ptr(self._dt), self._i0.ctypes.data_as(lp), ptr(self._f))
        self._tail = (ptr(self._other), ptr(self._hist), ptr(self._x), ptr(self._y), ptr(self._u), ptr(self._work))

    @property
    def state(self) -> np.ndarray:
        return self._x.copy()

    def step(self, u) -> np.ndarray:
        """Advance one step with external inputs ``u`` (w_gust_mps first) and return y[n] (a copy)."""
        self._other[: self._no] = u[1:]
        self._lib.mg_step(*self._args, float(u[0]), *self._tail)
        return self._y.copy()


def compiled_stepper(model) -> CompiledStepper | None:
    """Return a :class:`CompiledStepper` for ``model``, or None without the compiled library."""
    lib = _load()
    return None if lib is None else CompiledStepper(lib, model)
