"""Figs. 4.15-4.16: the 45 and 55 rpm case study (time response, Poincare map, spectrum,
lambda_max convergence) and its comparison table."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.integration import stepper
from drillstring_sim.model.config import ModelConfig

from drillstring_analysis.chaos import spectrum

from .markdown import Report, agreement, diff, fmt, table
from .thesis import CASE_RPMS

#: Sample rate of the case-study record [Hz].
RECORD_RATE_HZ = 20.0


@dataclass(frozen=True)
class CaseRecord:
    """Midspan x_2 [m] against time [s] from a point's final state, and its amplitude spectrum."""

    t: np.ndarray
    x: np.ndarray
    freqs_hz: np.ndarray
    amplitude: np.ndarray
    summary: dict          # spectrum.spectrum_summary: peaks, breadth


def case_record(cfg: ModelConfig, rpm: float, point, revolutions: float) -> CaseRecord:
    """Midspan motion for ``revolutions`` from the point's final state (on the attractor)."""
    system = ModalSystem.from_config(cfg)
    state = stepper.new_state(system, point.final_state[:system.state_size], 0.0)
    run = stepper.simulate(system, rpm, revolutions=revolutions, state=state, sampling="rate",
                           sample_rate_hz=RECORD_RATE_HZ)
    x = run.points["midspan_displacement"][:, 0]
    freqs, amp = spectrum.amplitude_spectrum(x, RECORD_RATE_HZ)
    return CaseRecord(run.t, x, freqs, amp, spectrum.spectrum_summary(x, RECORD_RATE_HZ))


def add_case_study(rep: Report, cfg: ModelConfig, result, revolutions: float) -> None:
    from drillstring_analysis.plots.reproduction import case_figure
    pts = {rpm: result.results[(0, i)] for i, rpm in enumerate(CASE_RPMS)}
    records = {rpm: case_record(cfg, rpm, p, revolutions) for rpm, p in pts.items()}
    case_figure(pts, records, rep.fig_dir / "case_study.png")
    p45, p55 = pts[45.0], pts[55.0]
    peaks45 = [pk["freq_hz"] for pk in records[45.0].summary["peaks"]]
    breadth = {rpm: rec.summary["breadth"] for rpm, rec in records.items()}
    peak45 = peaks45[0] if peaks45 else None
    rows = [["45 rpm: λ_max [1/s]", "< 0 (converges negative)", fmt(p45.max_lyapunov), agreement(p45.max_lyapunov < 0)],
            ["45 rpm: Poincaré map", "fixed point", p45.regime, agreement(p45.regime == "period-1")],
            ["45 rpm: spectrum peak [Hz]", "0.75 (single, = spin frequency)", fmt(peak45, 3), diff(peak45, 0.75, 3)],
            ["55 rpm: λ_max [1/s]", "> 0 (converges positive)", fmt(p55.max_lyapunov), agreement(p55.max_lyapunov > 0)],
            ["55 rpm: Poincaré map", "strange attractor (area-filling)", p55.regime, agreement(p55.regime == "chaotic")],
            ["55 rpm: spectrum", "broad", f"breadth {breadth[55.0]:.3f} (45 rpm: {breadth[45.0]:.3f})",
             agreement(breadth[55.0] > 10 * breadth[45.0])]]
    rep.add("## Figs. 4.15-4.16 — the 45 and 55 rpm case study (μ_b = 0.2)\n\n"
            + table(["quantity", "thesis", "package", "difference / agreement"], rows))
    rep.figure(rep.fig_dir / "case_study.png", "45 rpm (top) and 55 rpm (bottom): time response, Poincaré map, "
               "spectrum, λ_max convergence")
    rep.add("The thesis plots 60,000 section points at 55 rpm; we keep the last "
            f"{len(p55.poincare)} revolutions of the settling run. Spectrum breadth is the fraction of the "
            "spectral power outside the dominant peaks (`spectrum.spectral_breadth`).")
