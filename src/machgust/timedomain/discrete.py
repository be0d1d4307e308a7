"""The discrete-time aeroelastic gust block and its stepper — one model for every consumer (batch
simulation, JSBSim co-simulation, FMU export, MCAP replay).

A :class:`DiscreteModel` is a zero-order-hold discrete state space x[n+1] = A x[n] + B u[n],
y[n] = C x[n] + D u[n] at a fixed step ``dt_s``, whose inputs are

- ``w_gust_mps``: the vertical gust velocity at x = 0 [m/s]; the model feeds it to each chordwise gust
  zone z delayed by ``zone_delay_samples[z]`` steps (frozen turbulence: zone z at x_z sees
  w(t − x_z/U)). A delay of d + f samples (0 ≤ f < 1) is (1 − f)·w[n − d] + f·w[n − d − 1];
- further named inputs (rigid-body motion inputs of the couplings), passed straight to B and D.

So u[n] = [w_zone_1[n], …, w_zone_Z[n], other inputs…]; ``input_names`` lists only the external
inputs (``w_gust_mps`` first). Outputs carry the names and units of ``machgust psd`` plus the modal
coordinates.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import matrix_balance

from machgust.errors import InputError


@dataclass(frozen=True)
class DiscreteModel:
    """Discrete aeroelastic gust block (see the module docstring).

    Attributes
    ----------
    dt_s : step [s].
    a, b, c, d : float (n_x, n_x), (n_x, n_u), (n_y, n_x), (n_y, n_u) with n_u = n_zones + n_other.
    zone_delay_samples : float (n_zones,) — delay of each gust zone behind x = 0 [samples], ≥ 0.
    input_names, input_units : external inputs, ``w_gust_mps`` first, then the others.
    output_names, output_units : outputs (n_y,).
    state_names : (n_x,).
    """

    dt_s: float
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    zone_delay_samples: np.ndarray
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    state_names: tuple[str, ...]
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        n_x = self.a.shape[0]
        n_z = self.zone_delay_samples.size
        n_u = n_z + len(self.input_names) - 1
        shapes = {"a": (n_x, n_x), "b": (n_x, n_u), "c": (len(self.output_names), n_x),
                  "d": (len(self.output_names), n_u)}
        for name, shape in shapes.items():
            arr = getattr(self, name)
            if arr.shape != shape:
                raise InputError(f"DiscreteModel.{name}: shape {arr.shape}, expected {shape}")
            if not np.all(np.isfinite(arr)):
                raise InputError(f"DiscreteModel.{name}: contains NaN or inf")
        if not self.input_names or self.input_names[0] != "w_gust_mps":
            raise InputError("DiscreteModel.input_names: the first input must be 'w_gust_mps'")
        if np.any(self.zone_delay_samples < 0) or not np.all(np.isfinite(self.zone_delay_samples)):
            raise InputError("DiscreteModel.zone_delay_samples: delays must be finite and ≥ 0")
        for arr in (self.a, self.b, self.c, self.d, self.zone_delay_samples):
            arr.setflags(write=False)

    @property
    def n_zones(self) -> int:
        return int(self.zone_delay_samples.size)

    @property
    def n_states(self) -> int:
        return int(self.a.shape[0])

    @property
    def history(self) -> int:
        """Number of past gust samples the delay line keeps (largest delay + 2)."""
        return int(np.floor(self.zone_delay_samples.max(initial=0.0))) + 2

    def digest(self) -> str:
        """Return a SHA-256 over dt, the matrices and the delays (bit-exact identity of the model)."""
        h = hashlib.sha256()
        for arr in (np.float64(self.dt_s), self.a, self.b, self.c, self.d, self.zone_delay_samples):
            h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
        h.update("\0".join(self.input_names + self.output_names + self.state_names).encode())
        return h.hexdigest()

    def to_control(self):
        """Return a discrete ``control.StateSpace`` (inputs: the zone gusts, already delayed)."""
        import control

        inputs = [f"w_zone_{i + 1}_mps" for i in range(self.n_zones)] + list(self.input_names[1:])
        return control.ss(self.a, self.b, self.c, self.d, self.dt_s, states=list(self.state_names),
                          inputs=inputs, outputs=list(self.output_names), name="machgust_discrete")

    @property
    def n_other(self) -> int:
        """Number of inputs after the gust (commands, motion inputs)."""
        return len(self.input_names) - 1

    def with_other(self, zones: np.ndarray, other: np.ndarray | None = None) -> np.ndarray:
        """Return the full input u (n_samples, n_zones + n_other): the zone gusts ``zones`` (from
        :meth:`zone_inputs`) and the other inputs ``other`` (n_samples, n_other), zeros if None (``zones``
        itself when the model has no other inputs)."""
        if self.n_other == 0:
            return zones
        n = zones.shape[0]
        oth = np.zeros((n, self.n_other)) if other is None else np.asarray(other, float).reshape(n, self.n_other)
        return np.concatenate([zones, oth], axis=1)

    def zone_inputs(self, w: np.ndarray, w_history: np.ndarray | None = None) -> np.ndarray:
        """Return the zone gusts, float (n_samples, n_zones), for a gust record ``w`` (n_samples,).

        ``w_history`` holds the ``history`` samples before w[0] (oldest first; zeros if None).
        """
        w = np.asarray(w, float)
        hist = np.zeros(self.history) if w_history is None else np.asarray(w_history, float)
        full = np.concatenate([hist, w])
        base = np.arange(w.size) + hist.size
        d = np.floor(self.zone_delay_samples).astype(int)
        f = self.zone_delay_samples - d
        return (1.0 - f) * full[base[:, None] - d] + f * full[base[:, None] - d - 1]


class Stepper:
    """Step a :class:`DiscreteModel` one sample at a time, or run whole records.

    With the compiled library the two paths (and :func:`machgust.timedomain._native.compiled_stepper`) give the
    same bits; the numpy fallback of ``step`` rounds differently from ``run``."""

    def __init__(self, model: DiscreteModel):
        self.model = model
        self._x = np.zeros(model.n_states)
        self._hist = np.zeros(model.history)
        d = np.floor(model.zone_delay_samples).astype(int)
        self._i0 = model.history - 1 - d  # index of w[n − d] in the buffer after the shift
        self._f = model.zone_delay_samples - d

    def reset(self, x0: np.ndarray | None = None, w_history: np.ndarray | None = None) -> None:
        """Set the state (zeros if None) and the gust delay line (zeros if None)."""
        m = self.model
        self._x = np.zeros(m.n_states) if x0 is None else np.array(x0, float)
        self._hist = np.zeros(m.history) if w_history is None else np.array(w_history, float)
        if self._x.shape != (m.n_states,) or self._hist.shape != (m.history,):
            raise InputError(f"reset: x0 must have {m.n_states} and w_history {m.history} entries")

    @property
    def state(self) -> np.ndarray:
        return self._x.copy()

    def step(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        """Advance one step with external inputs ``u`` (``input_names`` order) and return y[n]."""
        m = self.model
        u = np.asarray(u, float)
        if u.shape != (len(m.input_names),) or not np.all(np.isfinite(u)):
            raise InputError(f"step: u must be {len(m.input_names)} finite inputs {m.input_names}")
        self._hist[:-1] = self._hist[1:]
        self._hist[-1] = u[0]
        zones = (1.0 - self._f) * self._hist[self._i0] + self._f * self._hist[self._i0 - 1]
        full_u = np.concatenate([zones, u[1:]])
        y = m.c @ self._x + m.d @ full_u
        self._x = m.a @ self._x + m.b @ full_u
        return y

    def run(self, w: np.ndarray, other: np.ndarray | None = None) -> np.ndarray:
        """Return outputs, float (n_samples, n_y), for a gust record w (n_samples,) and the other
        inputs (n_samples, n_other) (zeros if None), from the current state; the state and delay
        line advance to the end of the record."""
        m = self.model
        w = np.asarray(w, float)
        n = w.size
        zones = m.zone_inputs(w, self._hist[1:] if m.history > 1 else None) if n else np.zeros((0, m.n_zones))
        n_other = len(m.input_names) - 1
        oth = np.zeros((n, n_other)) if other is None else np.asarray(other, float).reshape(n, n_other)
        u = np.concatenate([zones, oth], axis=1)
        y, x_end = simulate_lti(m.a, m.b, m.c, m.d, u, self._x)
        self._x = x_end
        full = np.concatenate([self._hist, w])
        self._hist = full[-m.history :].copy()
        return y


def simulate_lti(a, b, c, d, u, x0):
    """Return (y (n, n_y), x[n]) of x[k+1] = A x + B u, y = C x + D u from x0, for inputs u (n, n_u).

    Runs in a small C loop compiled with gcc on first use (:mod:`machgust.timedomain._native`; the states are
    not stored, only the outputs) with the arithmetic of the compiled :class:`Stepper` step and of the
    exported FMU, so the three give the same bits; else in numpy step by step. The same machine and
    backend always give the same bits (replay relies on it).
    """
    from machgust.timedomain._native import lti_outputs

    u = np.asarray(u, float)
    n = u.shape[0]
    x = np.ascontiguousarray(np.asarray(x0, float)).copy()
    y = lti_outputs(a, b, c, d, u, x)
    if y is not None:
        return y, x
    bu, du = u @ b.T, u @ d.T
    xs = np.empty((n, a.shape[0]))
    for k in range(n):
        xs[k] = x
        x = a @ x + bu[k]
    return xs @ c.T + du, x


@dataclass(frozen=True)
class ModalForm:
    """A :class:`DiscreteModel` in its eigenvector coordinates (the same model with a diagonal A).

    With A = V Λ V⁻¹, the real modes r (eigenvalues ``lam_real``) and one mode z of each
    complex-conjugate pair (``lam_pair``, Im > 0) make the real state s = [r, Re z, Im z] (n_x,):
    x = V_r r + 2 Re(V_p z). ``b`` (n_x, n_u) drives s (the rows of V⁻¹B, pairs split into real and
    imaginary parts); ``c`` (n_y, n_x) reads it (C V_r, 2 Re(C V_p), −2 Im(C V_p)); ``d`` = D.
    ``condition`` = cond(V).
    """

    lam_real: np.ndarray
    lam_pair: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    w_real: np.ndarray
    w_pair: np.ndarray
    v_real: np.ndarray
    v_pair: np.ndarray
    condition: float

    def to_modal(self, x: np.ndarray) -> np.ndarray:
        """Return s = [r, Re z, Im z] of the physical state x (n_x,)."""
        z = self.w_pair @ x
        return np.ascontiguousarray(np.concatenate([(self.w_real @ x).real, z.real, z.imag]))

    def to_physical(self, s: np.ndarray) -> np.ndarray:
        nr, npairs = self.lam_real.size, self.lam_pair.size
        z = s[nr : nr + npairs] + 1j * s[nr + npairs :]
        return (self.v_real @ s[:nr]).real + 2.0 * (self.v_pair @ z).real


#: The modal batch path is used only when the eigenvector matrix is at most this ill-conditioned
#: (its rounding then stays ~cond·ε of the outputs; else the dense recursion runs).
MODAL_MAX_CONDITION = 1e8


def modal_form(model: DiscreteModel) -> ModalForm | None:
    """Return the model's :class:`ModalForm` (computed once per model), or None when A is too close to
    defective (cond(V) > :data:`MODAL_MAX_CONDITION`) or the diagonal form does not reproduce A to 1e-10."""
    key = model.digest()  # the cache lives in meta, which a copied model may share: key it by content
    cached = model.meta.get("_modal_form")
    if cached is not None and cached[0] == key:
        return cached[1]
    a = model.a
    # Diagonalise the balanced matrix (a diagonal similarity by powers of 2, exact): its eigenvectors
    # are better conditioned, and computed more accurately, than those of A as it stands.
    a_bal, (scale, _) = matrix_balance(a, permute=False, separate=True)
    lam, v_bal = np.linalg.eig(a_bal)
    v_bal = v_bal / np.linalg.norm(v_bal, axis=0)
    form = None
    cond = float(np.linalg.cond(v_bal))
    if np.isfinite(cond) and cond <= MODAL_MAX_CONDITION:
        w = np.linalg.inv(v_bal) / scale[None, :]
        v = v_bal * scale[:, None]
        real = lam.imag == 0.0  # LAPACK gives the real eigenvalues of a real matrix exactly zero imaginary parts
        upper = lam.imag > 0.0
        rebuilt = np.abs(v @ (lam[:, None] * w) - a).max() <= 1e-10 * max(np.abs(a).max(), 1e-300)
        if rebuilt and np.count_nonzero(upper) == np.count_nonzero(lam.imag < 0.0):
            wb, cv = w @ model.b, model.c @ v
            form = ModalForm(
                lam_real=np.ascontiguousarray(lam[real].real), lam_pair=lam[upper],
                b=np.vstack([wb[real].real, wb[upper].real, wb[upper].imag]),
                c=np.hstack([cv[:, real].real, 2.0 * cv[:, upper].real, -2.0 * cv[:, upper].imag]),
                d=model.d, w_real=w[real], w_pair=w[upper], v_real=v[:, real], v_pair=v[:, upper], condition=cond)
    model.meta["_modal_form"] = (key, form)
    return form


def simulate_modal(model: DiscreteModel, u: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (y (n, n_y), x[n]) like :func:`simulate_lti` on the model's matrices, computed in its modal
    coordinates (:func:`modal_form`): about four times fewer operations per step; long turbulence records
    take :func:`machgust.timedomain.gust_batch.simulate_gust_record`, which uses it for short ones.
    Differs from the dense recursion by rounding only (~cond(V)·ε); falls back to :func:`simulate_lti`
    when the modal form or the compiled loop is unavailable. Deterministic, the same bits at any BLAS
    thread count (the changes of coordinates run on one thread)."""
    from machgust.timedomain._blas import single_blas_thread
    from machgust.timedomain._native import modal_outputs

    form = modal_form(model)
    if form is not None:
        with single_blas_thread():
            s = form.to_modal(np.asarray(x0, float))
            y = modal_outputs(form, np.asarray(u, float), s)
            if y is not None:
                return y, form.to_physical(s)
    return simulate_lti(model.a, model.b, model.c, model.d, u, x0)
