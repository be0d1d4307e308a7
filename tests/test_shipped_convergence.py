"""The shipped scenarios' grids against the same scenario at 2.5× its chordwise box count (a finer grid
is the independent check): every ``psd`` output's rms, coupled and without interference, within 2 %, and
the c.g. acceleration ratio coupled / without interference within 1 %.

Each scenario is analysed once per grid (cached for the module); on two cores the SST's 250-box grid is the
longest part, about two minutes.
"""

from __future__ import annotations

import functools

import pytest

from helpers import SEED, SST
from machgust.campaigns.converge import NO_INTERFERENCE, own_box_count, study_outputs, with_box_count
from machgust.pipeline import load_scenario

pytestmark = pytest.mark.slow

FINER = 2.5
RMS_TOL = 0.02
RATIO_TOL = 0.01
SST_TAIL_TORQUE = ("tail_root_torque_Nm", "tail_root_torque_Nm" + NO_INTERFERENCE)
"""The SST's outputs the check does not meet at its 100 boxes (see the strict xfail below)."""


def _psd_rms(values: dict[str, float]) -> dict[str, float]:
    return {n: v for n, v in values.items() if not n.startswith(("CL_", "CM_", "root_"))}


SCENARIOS = {"seed": SEED, "sst": SST}


@functools.cache
def grids(name: str) -> tuple[dict[str, float], dict[str, float]]:
    """Return the psd rms of scenario ``name`` at its own box count and at 2.5× as many."""
    sc = load_scenario(SCENARIOS[name])
    coarse, _ = study_outputs(sc)
    fine, _ = study_outputs(with_box_count(sc, round(FINER * own_box_count(sc))))
    return _psd_rms(coarse), _psd_rms(fine)


def _ratio(v: dict[str, float]) -> float:
    return v["cg_accel_g"] / v["cg_accel_g" + NO_INTERFERENCE]


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_psd_rms_is_within_two_percent_of_the_grid_with_2_5_times_the_boxes(name):
    coarse, fine = grids(name)
    assert set(coarse) == set(fine) and any(n.endswith(NO_INTERFERENCE) for n in coarse)
    skip = SST_TAIL_TORQUE if name == "sst" else ()
    off = {n: coarse[n] / fine[n] - 1.0 for n in coarse if n not in skip}
    assert len(off) >= 12
    bad = {n: f"{100 * e:+.2f} %" for n, e in off.items() if abs(e) > RMS_TOL}
    assert not bad, bad


@pytest.mark.parametrize("name", SCENARIOS)
def test_cg_ratio_coupled_to_uncoupled_is_within_one_percent_of_the_finer_grid(name):
    coarse, fine = grids(name)
    assert _ratio(coarse) == pytest.approx(_ratio(fine), rel=RATIO_TOL)


@pytest.mark.xfail(strict=True, reason="SST tail-root torque at 100 boxes: +3.8 % coupled and +5.6 % without "
                   "interference against 250 boxes (its centre of pressure lies 0.3 m from the tail's elastic axis)")
def test_sst_tail_root_torque_is_within_two_percent_of_the_finer_grid():
    coarse, fine = grids("sst")
    for n in SST_TAIL_TORQUE:
        assert coarse[n] == pytest.approx(fine[n], rel=RMS_TOL), n
