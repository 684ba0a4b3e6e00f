"""The modal tables 4.1, 4.6 and 4.7 (no time integration, milliseconds) and their sections."""
from __future__ import annotations

import numpy as np

from drillstring_sim.model.config import ModelConfig
from drillstring_sim.model.modal import ModalModel, rayleigh_damping_ratio

from .markdown import Report, diff, fmt, table
from .thesis import ELEMENT_COUNTS, TABLE_4_1, TABLE_4_6, TABLE_4_7


def table_4_1(cfg: ModelConfig) -> tuple[str, np.ndarray]:
    """The markdown table and |package - thesis| [Hz] (mode x element count)."""
    got = np.array([ModalModel(cfg.replace(elements=n)).analysis.distinct_frequencies_hz(10)
                    for n in ELEMENT_COUNTS]).T
    parts = []
    for cols in (range(0, 3), range(3, 6)):
        headers = ["mode"] + [f"{h} ({ELEMENT_COUNTS[c]} el.)" for c in cols for h in ("thesis", "package", "Δ")]
        rows = [[m + 1] + [v for c in cols for v in (fmt(TABLE_4_1[m, c]), fmt(got[m, c]),
                                                    diff(got[m, c], TABLE_4_1[m, c]))] for m in range(10)]
        parts.append(table(headers, rows))
    return "\n".join(parts), np.abs(got - TABLE_4_1)


def table_4_6(cfg: ModelConfig) -> str:
    freqs = ModalModel(cfg).analysis.distinct_frequencies_hz(5)
    rows = []
    for m, (f_t, z_t) in enumerate(TABLE_4_6):
        zeta = rayleigh_damping_ratio(2 * np.pi * freqs[m], cfg.rayleigh_alpha, cfg.rayleigh_beta) if m else None
        rows.append([m + 1, fmt(f_t), fmt(freqs[m]), diff(freqs[m], f_t), fmt(z_t), fmt(zeta), diff(zeta, z_t)])
    return table(["mode", "f thesis [Hz]", "f package [Hz]", "Δf [Hz]", "ζ thesis", "ζ package", "Δζ"], rows)


def table_4_7(cfg: ModelConfig) -> tuple[str, dict]:
    """The markdown table and the package's {axial, torsional, lateral} frequencies [Hz]."""
    analysis = ModalModel(cfg).analysis
    weightless = ModalModel(cfg.replace(gravity=0.0)).analysis
    ours = {"axial": _first(analysis, "axial"), "torsional": _first(analysis, "torsional"),
            "lateral": _first(weightless, "flexible")}
    rows = [[k, fmt(a, 3), fmt(s, 3), fmt(ours[k], 3), diff(ours[k], s, 3), f"{100 * (ours[k] - a) / a:+.2f} %"]
            for k, (a, s) in TABLE_4_7.items()]
    return table(["vibration", "analytical (thesis) [Hz]", "thesis software [Hz]", "package [Hz]",
                  "Δ vs thesis software [Hz]", "package vs analytical"], rows), ours


def _first(analysis, kind: str) -> float:
    return next(m.frequency_hz for m in analysis.modes if m.kind == kind)


def add_modal_sections(rep: Report, cfg: ModelConfig) -> None:
    """Tables 4.1, 4.6 and 4.7 with what they show."""
    t41, err = table_4_1(cfg)
    err_no_outlier = err.copy()
    err_no_outlier[9, 1] = 0.0
    rep.add("## Table 4.1 — natural-frequency convergence [Hz]\n\n" + t41)
    rep.add(f"Largest difference {err.max():.4f} Hz (mode 10, 6 elements: the first axial mode); all others "
            f"≤ {err_no_outlier.max():.4f} Hz, i.e. within the table's last printed digits. The 6-element "
            "mode-10 value lies on the exact discrete dispersion curve of linear axial elements "
            "(tested in `test/test_modal.py`), so the printed 56.3502 looks like a transcription slip for "
            "56.38. The pendulum frequency (mode 2) falls with refinement as printed because the gravity "
            "tension is held at each element's top-node value (`gravity_tension = element_top`).")
    rep.add("## Table 4.6 — free-free frequencies and damping ratios (10 elements)\n\n" + table_4_6(cfg))
    rep.add("The damping ratios follow from Rayleigh damping, 2ζω = α + βω² with α = 0, β = 0.02 s; they agree "
            "to the printed digits. The rigid translation has no damping ratio (ω = 0).")
    t47, ours47 = table_4_7(cfg)
    rep.add("## Table 4.7 — lowest axial, torsional and lateral frequencies\n\n" + t47)
    rep.add(f"Torsion matches the thesis's software. The axial mode does not: the 10-element model gives "
            f"{ours47['axial']:.3f} Hz, converging from above to the fixed-free closed form 56.219 Hz as "
            "consistent-mass linear elements must; the thesis's 56.568 Hz does not follow from its own model "
            "and we do not tune to it. The lateral entry is the first flexible free-free mode of the weightless "
            "collar (the closed form is Euler-Bernoulli and weightless); with gravity the same mode is "
            f"{TABLE_4_1[2, 3]:.4f} Hz (Table 4.1, mode 3). Shear flexibility and rotary inertia put the "
            "Timoshenko value slightly below Euler-Bernoulli.")
