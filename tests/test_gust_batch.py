"""The path of long gust records (machgust.timedomain.gust_batch): FFT convolution for the fast modes,
the modal recursion for the slow ones, against the dense recursion and the modal path."""

from __future__ import annotations

import numpy as np
import pytest

from machgust.timedomain.discrete import DiscreteModel, simulate_lti, simulate_modal
from machgust.timedomain.gust_batch import MIN_RECORD_IMPULSES, gust_plan, simulate_gust_record


def _small_model() -> DiscreteModel:
    """Three gust zones at fractional delays, a command input, and modes of every kind: fast real and
    complex ones, a slow pair (time constant 2000 steps) and a pure integrator (|λ| = 1)."""
    rng = np.random.default_rng(4)
    lam = [0.9, 0.5, -0.3]
    blocks = [np.array([[0.95 * np.cos(0.3), -0.95 * np.sin(0.3)], [0.95 * np.sin(0.3), 0.95 * np.cos(0.3)]]),
              np.array([[0.9995 * np.cos(0.01), -0.9995 * np.sin(0.01)],
                        [0.9995 * np.sin(0.01), 0.9995 * np.cos(0.01)]])]
    a = np.zeros((8, 8))
    a[0, 0], a[1, 1], a[2, 2], a[7, 7] = *lam, 1.0
    a[3:5, 3:5], a[5:7, 5:7] = blocks
    t = np.eye(8) + 0.3 * rng.standard_normal((8, 8))  # a non-orthogonal basis
    a = t @ a @ np.linalg.inv(t)
    b = rng.standard_normal((8, 4))
    c = rng.standard_normal((3, 8))
    d = rng.standard_normal((3, 4))
    return DiscreteModel(0.01, a, b, c, d, np.array([0.0, 2.4, 5.75]), ("w_gust_mps", "delta_cmd_rad"),
                         ("m/s", "rad"), ("y1", "y2", "y3"), ("-", "-", "-"), tuple(f"x{i}" for i in range(8)))


def test_small_model_matches_the_dense_recursion_with_state_history_and_commands():
    dm = _small_model()
    plan = gust_plan(dm, max_lags=512)
    # the slow pair and the integrator are slow whatever the cost model's split of the others
    lam = np.concatenate([plan.form.lam_real, plan.form.lam_pair, plan.form.lam_pair])
    assert plan is not None and plan.fast.size >= 1 and np.abs(lam[plan.slow]).max() == pytest.approx(1.0)
    assert np.count_nonzero(np.abs(lam[plan.slow]) > 0.999) == 3
    n = 6000
    assert n >= MIN_RECORD_IMPULSES * plan.lags
    rng = np.random.default_rng(8)
    w, hist = rng.standard_normal(n), rng.standard_normal(dm.history)
    cmd = np.where(np.arange(n) % 900 < 300, 0.2, 0.0)[:, None]  # steps: an input the taps never see
    x0 = rng.standard_normal(8)
    y, x = simulate_gust_record(dm, w, x0, hist, cmd, max_lags=512)
    y_ref, x_ref = simulate_lti(dm.a, dm.b, dm.c, dm.d, dm.with_other(dm.zone_inputs(w, hist), cmd), x0)
    # both are rounding away from the exact recursion; the integrator's state grows to ~|b|·√n
    scale = np.abs(y_ref).max(axis=0)
    assert np.all(np.abs(y - y_ref).max(axis=0) < 1e-11 * scale)
    assert np.abs(x - x_ref).max() < 1e-11 * np.abs(x_ref).max()


def test_short_records_take_the_modal_path_bit_for_bit():
    dm = _small_model()
    plan = gust_plan(dm, max_lags=512)
    n = MIN_RECORD_IMPULSES * plan.lags - 1
    w = np.random.default_rng(2).standard_normal(n)
    y, x = simulate_gust_record(dm, w, np.zeros(8), max_lags=512)
    y_m, x_m = simulate_modal(dm, dm.with_other(dm.zone_inputs(w)), np.zeros(8))
    assert np.array_equal(y, y_m) and np.array_equal(x, x_m)


def test_sst_record_with_commands_matches_the_modal_path_and_keeps_its_bits_under_any_thread_count(sst_time_model):
    from threadpoolctl import threadpool_limits

    dm = sst_time_model.discrete
    plan = gust_plan(dm)
    assert plan is not None and dm.n_other >= 1
    n = max(MIN_RECORD_IMPULSES * plan.lags, 20_000)
    rng = np.random.default_rng(11)
    w, hist = rng.standard_normal(n), rng.standard_normal(dm.history)
    cmd = 0.01 * rng.standard_normal((n, dm.n_other))
    x0 = simulate_modal(dm, dm.with_other(dm.zone_inputs(rng.standard_normal(4000))), np.zeros(dm.n_states))[1]
    runs = []
    for threads in (1, 2):
        with threadpool_limits(threads):
            runs.append(simulate_gust_record(dm, w, x0, hist, cmd))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    y, x = runs[0]
    y_m, x_m = simulate_modal(dm, dm.with_other(dm.zone_inputs(w, hist), cmd), x0)
    # each path is within 1e-8 of an 80-bit run (test_statespace); so are they of each other
    peak = np.abs(y_m).max(axis=0)
    err = np.abs(y - y_m).max(axis=0)[peak > 0] / peak[peak > 0]
    assert err.max() < 1e-8, dict(zip(np.array(dm.output_names)[peak > 0], err, strict=True))
    assert np.abs(x - x_m).max() < 1e-8 * np.abs(x_m).max()


def test_modal_path_keeps_its_end_state_bits_under_any_thread_count(sst_time_model):
    from threadpoolctl import threadpool_limits

    dm = sst_time_model.discrete
    rng = np.random.default_rng(12)
    u = dm.with_other(dm.zone_inputs(rng.standard_normal(3000)), 0.01 * rng.standard_normal((3000, dm.n_other)))
    x0 = 1e-3 * rng.standard_normal(dm.n_states)
    runs = []
    for threads in (1, 2):
        with threadpool_limits(threads):
            runs.append(simulate_modal(dm, u, x0))
    assert np.abs(runs[0][1]).max() > 0.0
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


def test_a_model_without_fast_modes_falls_back():
    dm = _small_model()
    slow = DiscreteModel(**{**{f: getattr(dm, f) for f in dm.__dataclass_fields__}, "a": 1.0001 * np.eye(8)})
    assert gust_plan(slow) is None
    w = np.random.default_rng(3).standard_normal(3000)
    y, _ = simulate_gust_record(slow, w, np.zeros(8))
    assert np.array_equal(y, simulate_modal(slow, slow.with_other(slow.zone_inputs(w)), np.zeros(8))[0])
