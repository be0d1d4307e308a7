"""Long gust records in one pass: the gust-to-output convolution by FFT where the model forgets fast.

A turbulence record drives a :class:`~machgust.timedomain.discrete.DiscreteModel` through its gust
input w alone (the zone taps are delayed copies of w) and through its other inputs (commands, motion),
most of them zero. The modal recursion of :func:`~machgust.timedomain.discrete.simulate_modal` pays
n_x·(n_zones + n_y) multiplications per step for that; this path splits the model's modes by memory:

- a *fast* mode is one whose impulse response falls below :data:`IMPULSE_TOL` of its start (its
  tail's sum included) within :data:`MAX_IMPULSE_LAGS` steps. The fast modes' outputs (with D) are the
  convolution of w with their impulse response from w, h_w (lags, n_y), computed once per model by the
  modal recursion itself, plus, for each other input that is not zero, the convolution with its own
  impulse response; both by overlap-save FFT, a few hundred operations per step and output;
- the *slow* modes (rigid-body-like roots with time constants of seconds, any root on or outside the
  unit circle) keep the modal recursion, driven by their forcing from w through the zone taps (a short
  FIR, by the same FFT) and from the other inputs.

The convolution starts from a zero gust before the record's history, so the fast modes' state at the
start is corrected by the state that history alone would have built (the model's own recursion over the
history's zone inputs, from rest), and the rest of the given state enters as the fast modes' free
response. The fast modes' final state is the recursion over the record's last ``lags`` steps from rest
(what came before has decayed below the tolerance). The result differs from the modal recursion by
rounding and by the truncated tails (≤ :data:`IMPULSE_TOL`); it is deterministic: NumPy's FFT and the
BLAS products on one thread (:func:`machgust.timedomain._blas.single_blas_thread`) do not depend on the
thread count. Records shorter than four impulse lengths, models without a modal form or without fast
modes go through :func:`~machgust.timedomain.discrete.simulate_modal` unchanged.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass, replace

import numpy as np

from machgust.timedomain.discrete import DiscreteModel, ModalForm, modal_form, simulate_modal

#: A mode is fast when |λ|^L / (1 − |λ|) (its impulse response's tail beyond L steps, relative to its
#: start) is below this within :data:`MAX_IMPULSE_LAGS` steps.
IMPULSE_TOL = 1e-16
#: The longest impulse response the FFT path convolves with [steps].
MAX_IMPULSE_LAGS = 8192
#: The longest FFT the path takes beyond twice the impulse length (its spectra are kept per model).
MAX_FFT = 65536
#: The fixed cost of a segment of the overlap-save loop (its Python and call overhead) in the operation
#: count of :func:`_split` (~0.1 ms).
SEGMENT_COST = 2e5
#: The FFT path runs when the record is at least this many impulse lengths long.
MIN_RECORD_IMPULSES = 4


@dataclass
class GustPlan:
    """The split of a model's modes and the fast modes' impulse responses (see the module docstring)."""

    form: ModalForm
    fast: np.ndarray  # indices into the modal state s = [r, Re z, Im z] of the fast modes
    slow: np.ndarray
    fast_form: ModalForm
    slow_form: ModalForm | None
    lags: int  # length of the impulse responses (fast modes' memory plus the zone taps)
    nfft: int
    h_w_f: np.ndarray  # rfft of the fast impulse response from w, (n_y, nfft/2 + 1)
    k_slow_f: np.ndarray | None  # rfft of the slow modes' forcing per unit w, (n_slow, nfft/2 + 1)
    h_other_f: dict[int, np.ndarray]  # rfft of the fast impulse response from other input c (filled on use)


def _state_rows(form: ModalForm, real: np.ndarray, pair: np.ndarray) -> np.ndarray:
    """Return the indices in s = [r, Re z, Im z] of the real modes ``real`` and the pairs ``pair`` (masks)."""
    nr, npairs = form.lam_real.size, form.lam_pair.size
    return np.concatenate([np.flatnonzero(real), nr + np.flatnonzero(pair), nr + npairs + np.flatnonzero(pair)])


def _sub_form(form: ModalForm, real: np.ndarray, pair: np.ndarray, with_d: bool) -> ModalForm:
    rows = _state_rows(form, real, pair)
    return replace(form, lam_real=np.ascontiguousarray(form.lam_real[real]), lam_pair=form.lam_pair[pair],
                   b=form.b[rows], c=form.c[:, rows], d=form.d if with_d else np.zeros_like(form.d),
                   w_real=form.w_real[real], w_pair=form.w_pair[pair], v_real=form.v_real[:, real],
                   v_pair=form.v_pair[:, pair])


def _mode_lags(lam: np.ndarray) -> np.ndarray:
    """Steps after which |λ|^L/(1 − |λ|) < IMPULSE_TOL (inf for |λ| ≥ 1)."""
    mag = np.abs(lam)
    out = np.full(mag.shape, np.inf)
    ok = mag < 1.0
    small = ok & (mag < 1e-300)
    out[small] = 1.0
    mid = ok & ~small
    out[mid] = np.ceil(np.log(IMPULSE_TOL * (1.0 - mag[mid])) / np.log(mag[mid]))
    return np.maximum(out, 1.0)


def _zone_kernel(model: DiscreteModel, b_zones: np.ndarray) -> np.ndarray:
    """Return K (history, rows): the forcing b_zones·u_zones[n] = Σ_l K[l] w[n − l] of the zone taps."""
    d = np.floor(model.zone_delay_samples).astype(int)
    f = model.zone_delay_samples - d
    k = np.zeros((model.history, b_zones.shape[0]))
    np.add.at(k, d, (1.0 - f)[:, None] * b_zones.T)
    np.add.at(k, d + 1, f[:, None] * b_zones.T)
    return k


def gust_plan(model: DiscreteModel, max_lags: int = MAX_IMPULSE_LAGS) -> GustPlan | None:
    """Return the model's :class:`GustPlan` (computed once per model and ``max_lags``), or None when the
    model has no modal form or no fast mode."""
    key = (model.digest(), max_lags)
    cached = model.meta.get("_gust_plan")
    if cached is not None and cached[0] == key:
        return cached[1]
    plan = _make_plan(model, max_lags)
    model.meta["_gust_plan"] = (key, plan)
    return plan


def _split(form: ModalForm, zl: int, n_y: int, max_lags: int) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Return (fast real modes, fast pairs, lags, nfft): the memory threshold that minimises the
    operations per step, an FFT channel per output and per slow state costing ~5·log2(nfft) per output
    sample of the segment, a slow state ~2·n_y more in the recursion and its output product."""
    lr, lp = _mode_lags(form.lam_real), _mode_lags(form.lam_pair)
    best = None
    for cap in np.unique(np.concatenate([lr, lp])):
        if cap > max_lags - zl:
            break
        real, pair = lr <= cap, lp <= cap
        n_slow = int((~real).sum() + 2 * (~pair).sum())
        lags = int(cap) + zl
        smallest = 1 << int(np.ceil(np.log2(2 * lags)))
        for nfft in (smallest << i for i in range(5) if i == 0 or smallest << i <= MAX_FFT):
            seg = nfft - lags + 1
            cost = ((1 + n_y + n_slow) * 5.0 * np.log2(nfft) * nfft + SEGMENT_COST) / seg + n_slow * (2 * n_y + 4)
            if best is None or cost < best[0]:
                best = (cost, real, pair, lags, nfft)
    if best is None:
        return np.zeros(lr.size, bool), np.zeros(lp.size, bool), 0, 0
    return best[1], best[2], best[3], best[4]


def _make_plan(model: DiscreteModel, max_lags: int) -> GustPlan | None:
    from machgust.timedomain._native import modal_outputs

    form = modal_form(model)
    if form is None:
        return None
    real, pair, lags, nfft = _split(form, model.history, model.c.shape[0], max_lags)
    if not (real.any() or pair.any()):
        return None
    fast, slow = _state_rows(form, real, pair), _state_rows(form, ~real, ~pair)
    fast_form = _sub_form(form, real, pair, with_d=True)
    slow_form = _sub_form(form, ~real, ~pair, with_d=False) if slow.size else None
    # The fast modes' response to a unit gust at n = 0 (from rest, zero history), D included.
    unit = np.zeros(lags)
    unit[0] = 1.0
    h_w = modal_outputs(fast_form, model.with_other(model.zone_inputs(unit)), np.zeros(fast.size))
    if h_w is None:
        return None
    k_slow_f = None
    if slow_form is not None:
        k_slow = _zone_kernel(model, slow_form.b[:, : model.n_zones])
        k_slow_f = np.fft.rfft(k_slow.T, nfft, axis=-1)
    return GustPlan(form, fast, slow, fast_form, slow_form, lags, nfft, np.fft.rfft(h_w.T, nfft, axis=-1), k_slow_f,
                    {})


def _other_response(plan: GustPlan, model: DiscreteModel, c: int) -> np.ndarray:
    from machgust.timedomain._native import modal_outputs

    if c not in plan.h_other_f:
        u = np.zeros((plan.lags, model.b.shape[1]))
        u[0, model.n_zones + c] = 1.0
        h = modal_outputs(plan.fast_form, u, np.zeros(plan.fast.size))
        assert h is not None  # the plan exists only with the compiled recursion
        plan.h_other_f[c] = np.fft.rfft(h.T, plan.nfft, axis=-1)
    return plan.h_other_f[c]


def simulate_gust_record(model: DiscreteModel, w: np.ndarray, x0: np.ndarray, w_history: np.ndarray | None = None,
                         other: np.ndarray | None = None,
                         max_lags: int = MAX_IMPULSE_LAGS) -> tuple[np.ndarray, np.ndarray]:
    """Return (y (n, n_y), x[n]) of ``model`` from state ``x0`` on the gust record ``w`` (n,) with the
    ``history`` samples ``w_history`` before it (zeros if None) and the other inputs ``other``
    (n, n_other; zeros if None): :func:`~machgust.timedomain.discrete.simulate_modal` on
    ``model.with_other(model.zone_inputs(w, w_history), other)`` to rounding, by the path of the module
    docstring."""
    from machgust.timedomain._blas import single_blas_thread

    w = np.asarray(w, float)
    n = w.size
    hist = np.zeros(model.history) if w_history is None else np.asarray(w_history, float)
    oth = None if other is None else np.asarray(other, float).reshape(n, model.n_other)
    plan = gust_plan(model, max_lags)
    if plan is None or n < MIN_RECORD_IMPULSES * plan.lags:
        return simulate_modal(model, model.with_other(model.zone_inputs(w, hist), oth), x0)
    with single_blas_thread():
        return _run(model, plan, w, np.asarray(x0, float), hist, oth)


class _SlowModes:
    """The slow modes' recursion, segment by segment: forcing from the segment's gust spectrum (the zone
    taps' FIR) and the other inputs, the compiled diagonal recursion, their outputs."""

    def __init__(self, form: ModalForm, k_f: np.ndarray | None, n_zones: int, lib) -> None:
        assert k_f is not None and lib is not None
        self.k_f, self.lib = k_f, lib
        self.lam = [np.ascontiguousarray(a, dtype=float) for a in (form.lam_real, form.lam_pair.real,
                                                                   form.lam_pair.imag)]
        self.c_t = np.ascontiguousarray(form.c.T)
        self.b_other = np.ascontiguousarray(form.b[:, n_zones:].T)

    def advance(self, spec: np.ndarray, first: int, m: int, other: np.ndarray | None, s: np.ndarray) -> np.ndarray:
        """Return the outputs of ``m`` steps, advancing the slow state ``s`` in place."""
        nfft = 2 * (spec.size - 1)
        bu = np.fft.irfft(self.k_f * spec, nfft, axis=-1)[:, first : first + m].T
        if other is not None:
            bu = bu + other @ self.b_other
        bu = np.ascontiguousarray(bu)
        sout = np.empty_like(bu)
        dp = ctypes.POINTER(ctypes.c_double)
        self.lib.mg_modal_states(m, self.lam[0].size, self.lam[1].size,
                                 *(a.ctypes.data_as(dp) for a in (*self.lam, bu, sout, s)))
        return sout @ self.c_t


def _run(model: DiscreteModel, plan: GustPlan, w: np.ndarray, x0: np.ndarray, hist: np.ndarray,
         oth: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    from machgust.timedomain._native import _load, modal_outputs

    n = w.size
    lib = _load()
    form, lags, nfft, zl = plan.form, plan.lags, plan.nfft, model.history
    s0 = form.to_modal(x0)
    # The fast modes' start: what the history alone would have built is inside the convolution.
    s_corr = np.zeros(plan.fast.size)
    modal_outputs(plan.fast_form, model.with_other(model.zone_inputs(hist)), s_corr)
    s_free = np.ascontiguousarray(s0[plan.fast] - s_corr)
    wp = np.concatenate([np.zeros(lags - 1), hist, w])  # y[n] = Σ_k h[k] wp[lags − 1 + zl + n − k]
    active = [] if oth is None else [c for c in range(model.n_other) if np.any(oth[:, c])]
    op = np.zeros((0, 0)) if oth is None else np.concatenate([np.zeros((lags - 1, model.n_other)), oth])
    h_o = {c: _other_response(plan, model, c) for c in active}
    s_slow = np.ascontiguousarray(s0[plan.slow])
    slow = None if plan.slow_form is None else _SlowModes(plan.slow_form, plan.k_slow_f, model.n_zones, lib)
    y = np.empty((n, model.c.shape[0]))
    seg = nfft - lags + 1
    for lo in range(0, n, seg):
        m = min(seg, n - lo)
        spec = np.fft.rfft(wp[zl + lo : zl + lo + lags - 1 + m], nfft)
        yf = plan.h_w_f * spec
        for c in active:
            yf += h_o[c] * np.fft.rfft(op[lo : lo + lags - 1 + m, c], nfft)
        y[lo : lo + m] = np.fft.irfft(yf, nfft, axis=-1)[:, lags - 1 : lags - 1 + m].T
        if slow is not None:
            y[lo : lo + m] += slow.advance(spec, lags - 1, m, op[lags - 1 + lo : lags - 1 + lo + m] if active else None,
                                           s_slow)
    # The fast modes' free response from the rest of the start state (decayed within the lags).
    nf = min(lags, n)
    free = modal_outputs(replace(plan.fast_form, d=np.zeros_like(form.d)), np.zeros((nf, model.b.shape[1])), s_free)
    assert free is not None  # a plan exists only with the compiled recursion
    y[:nf] += free
    # The fast modes' end state: the recursion over the last lags steps from rest.
    s_fast = np.zeros(plan.fast.size)
    tail_hist = wp[n - 1 : n - 1 + zl]  # the zl samples before w[n − lags]
    tail_other = None if oth is None else oth[n - lags :]
    modal_outputs(plan.fast_form, model.with_other(model.zone_inputs(w[n - lags :], tail_hist), tail_other), s_fast)
    s_end = np.empty(s0.size)
    s_end[plan.fast], s_end[plan.slow] = s_fast, s_slow
    return y, form.to_physical(s_end)
