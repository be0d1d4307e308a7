"""The PSD gust analysis of a scenario: modes → GAFs → p-k roots → FRFs → PSD statistics.

Seed eqs. (16)–(17) give the frequency response of the free-free flexible airplane to a sinusoidal gust;
eqs. (18)–(23) its response PSD, rms, Ā and N0 under the von Kármán spectrum.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from machgust.errors import InputError
from machgust.gust.section import TurbulenceSpec, scenario_turbulence
from machgust.gust.spectra import SPECTRUM_KINDS, turbulence_psd
from machgust.response.frequency import (
    DEFAULT_N_FREQ,
    AeroelasticSystem,
    ResponseStats,
    Root,
    aeroelastic_roots,
    aeroelastic_system,
    check_resolution,
    frequency_grid,
    modal_frf,
    require_stable,
    response_statistics,
    spectrum_tail_variance,
    truncation_estimate,
)
from machgust.response.loads import OutputSet, build_outputs, output_frf
from machgust.scenario.loader import Scenario

log = logging.getLogger(__name__)


TRUNCATION_WARN = 0.05  # warn when the spectrum beyond the GAF table may add more than this to an rms


@dataclass(frozen=True)
class PsdAnalysis:
    """Everything the ``psd`` command computes for one scenario (see :func:`analyse_psd`).

    Attributes
    ----------
    turbulence : the turbulence used; ``interference`` whether components were solved together.
    system, outputs : the modal equations and output maps; ``roots`` the p-k roots.
    stats : PSD statistics of all outputs; ``correlation_pairs`` the load pairs reported.
    timing_s : wall-clock seconds of the stages (``gaf``, ``roots``, ``frf_psd``).
    tail_variance : ∫ Φ_w dω beyond the frequency grid [m²/s²] (the GAF table's k range ends there).
    truncation : float (n_out,) — each output's estimated relative rms increase from that part of the
        spectrum (:func:`machgust.response.frequency.truncation_estimate`).
    """

    turbulence: TurbulenceSpec
    interference: bool
    system: AeroelasticSystem
    outputs: OutputSet
    roots: tuple[Root, ...]
    stats: ResponseStats
    correlation_pairs: tuple[tuple[str, str], ...]
    timing_s: dict[str, float]
    tail_variance: float
    truncation: np.ndarray

    @property
    def names(self) -> tuple[str, ...]:
        """The outputs' names (loads, accelerations, modal coordinates)."""
        return tuple(self.stats.names)

    def rms(self, name: str) -> float:
        """Return the rms of output ``name`` [its unit] (per the scenario's σ_w; seed eq. (20))."""
        return float(self.stats.rms[self._index(name)])

    def n0_hz(self, name: str) -> float:
        """Return the characteristic frequency N0 [Hz] of output ``name`` (seed eq. (21))."""
        return float(self.stats.n0_hz[self._index(name)])

    def summary(self) -> dict[str, Any]:
        """Return the ``psd`` command's JSON-able result (keys in docs/cli.md)."""
        return psd_result(self)

    def _index(self, name: str) -> int:
        try:
            return list(self.stats.names).index(name)
        except ValueError:
            raise InputError(f"{name}: not an output; the outputs are {', '.join(self.stats.names)}") from None


def analyse_psd(scenario: Scenario, *, interference: bool | None = None, spectrum: str | None = None,
                n_freq: int = DEFAULT_N_FREQ, pilot_x_m: float | None = None, n_k: int | None = None) -> PsdAnalysis:
    """Return the PSD gust analysis of a scenario with a ``[structure]`` section.

    Raises
    ------
    InputError
        Without ``[structure]``, or on bad options.
    ModelError
        If the airplane is statically unstable (c.g. behind the neutral point, checked before the p-k
        solve) or an aeroelastic root is unstable (naming the mode and frequency).
    """
    from machgust.aero.coefficients import aero_from_scenario
    from machgust.aero.gaf import BAND_POINTS, default_k, generalized_forces, warn_box_band
    from machgust.response.stability import require_statically_stable, static_stability
    from machgust.structure.modes import NO_STRUCTURE_HINT, scenario_modal_model

    if scenario.structure is None:
        raise InputError(f"{scenario.source}: no [structure] section; the PSD needs modes: {NO_STRUCTURE_HINT}")
    turb = scenario_turbulence(scenario)
    if spectrum is not None:
        if spectrum not in SPECTRUM_KINDS:
            raise InputError(f"--spectrum: {spectrum!r} is not one of {', '.join(SPECTRUM_KINDS)}")
        turb = replace(turb, spectrum=spectrum)
    if n_freq < 100:
        raise InputError(f"--n-freq: {n_freq} is too few frequency points (use ≥ 100)")
    fl, ref = scenario.flight, scenario.reference
    model = scenario_modal_model(scenario)
    setup = aero_from_scenario(scenario, interference=interference)
    require_statically_stable(static_stability(setup, ref, model.x_cg_m))
    t0 = time.perf_counter()
    k = default_k(float(model.freq_hz.max()), ref.b_ref_m, fl.velocity_mps, BAND_POINTS if n_k is None else n_k,
                  scenario.aero.max_frequency_hz)
    warn_box_band(setup, float(k[-1]), ref.b_ref_m)
    gaf = generalized_forces(setup, model, k,
                             q_pa=fl.dynamic_pressure_pa, velocity_mps=fl.velocity_mps, keep_solutions=True)
    t1 = time.perf_counter()
    system = aeroelastic_system(model, gaf, delay_x_m=ref.x_m)
    roots = aeroelastic_roots(system)
    require_stable(roots)
    outputs = build_outputs(model, gaf, pilot_x_m=pilot_x_m, delay_x_m=ref.x_m)
    t2 = time.perf_counter()
    omega = frequency_grid(system, n_freq)
    check_resolution(omega, roots)
    h_y = output_frf(system, outputs, omega, modal_frf(system, omega))
    phi_w = turbulence_psd(turb.spectrum, omega, turb.sigma_w_mps, turb.scale_m, fl.velocity_mps)
    stats = response_statistics(h_y, omega, phi_w, turb.sigma_w_mps, outputs.names, outputs.units)
    tail = spectrum_tail_variance(
        lambda w: turbulence_psd(turb.spectrum, w, turb.sigma_w_mps, turb.scale_m, fl.velocity_mps), omega[-1])
    truncation = truncation_estimate(h_y[-1], stats.rms**2, tail)
    for name, t in zip(outputs.names, truncation, strict=True):
        if t > TRUNCATION_WARN:
            log.warning("%s: the spectrum beyond %.3g Hz (the end of the GAF table) may add about %.0f %% to the rms; "
                        "the psd rms leaves it out", name, omega[-1] / (2 * math.pi), 100 * t)
    t3 = time.perf_counter()
    pairs = []
    for st in model.stations:
        loads = [n for n in outputs.names if n.startswith(st.name + "_")]
        pairs += list(itertools.combinations(loads, 2))
    return PsdAnalysis(turb, setup.interference, system, outputs, roots, stats, tuple(pairs),
                       {"gaf": t1 - t0, "roots_outputs": t2 - t1, "frf_psd": t3 - t2}, tail, truncation)


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def psd_result(a: PsdAnalysis) -> dict[str, Any]:
    """Return the JSON-able result of ``machgust psd`` for an analysis."""
    s = a.stats
    result: dict[str, Any] = {
        "sigma_w_mps": a.turbulence.sigma_w_mps,
        "scale_m": a.turbulence.scale_m,
        "spectrum": a.turbulence.spectrum,
        "interference": a.interference,
        "modes": [{"name": r.name, "freq_hz": r.freq_hz, "damping_ratio": r.damping_ratio} for r in a.roots],
        "stable": all(r.stable for r in a.roots),
        "frequency_grid_hz": [float(s.omega[0] / (2 * math.pi)), float(s.omega[-1] / (2 * math.pi)), int(s.omega.size)],
        "outputs": {n: {"unit": u, "rms": float(s.rms[i]), "A_bar": float(s.a_bar[i]), "N0_hz": _finite(s.n0_hz[i]),
                        "rms_tail_rel": float(a.truncation[i])}
                    for i, (n, u) in enumerate(zip(s.names, s.units, strict=True))},
        "gust_variance_beyond_grid": a.tail_variance / a.turbulence.sigma_w_mps**2,
        "correlations": {f"{x}|{y}": s.rho(x, y) for x, y in a.correlation_pairs},
        "timing_s": a.timing_s,
    }
    return result
