"""The section 3.4 parameter studies: chaos onset against mu_b, collar length and clearance."""
from __future__ import annotations

import numpy as np

from .markdown import ONSET_HEADERS, Report, onset_rows, table

#: (study, configuration field, label with unit).
STUDIES = (("friction", "friction_coefficient", "μ_b"), ("collar_length", "collar_length", "L [m]"),
           ("clearance", "clearance", "s_0 [m]"))


def add_parameter_sections(rep: Report, results: dict, step: float) -> None:
    rep.add("## Section 3.4 parameter studies (μ_b, collar length, clearance)\n\nDefault model (L = 23 m, "
            "μ_b = 0.2, s_0 = 0.0254 m) with one parameter changed; the published onsets (section 4.3.2) are "
            "not in the excerpt, so the thesis column is empty.")
    for name, key, label in STUDIES:
        res = results[name][0]
        rows, _ = onset_rows(res, key, None, step)
        rep.add(f"### {label}\n\n" + table([label] + ONSET_HEADERS, rows))
        figs = rep.grid_figures(res, name)
        rep.figure(figs["bifurcation"], f"Bifurcation diagrams vs rpm for each {label}")
        rep.figure(figs["lyapunov"], f"λ_max vs rpm for each {label}")
        rep.figure(figs["onset"], f"chaos onset vs {label}")
        if name == "clearance":
            rep.figure(figs["regime_map"], "regime map over rpm × clearance")
        rep.add(trend_discussion(res, key, label))


def trend_discussion(result, key: str, label: str) -> str:
    lines = result.lines_summary()
    have = [(ln["parameters"][key], ln["onset_rpm"]) for ln in lines if ln["onset_rpm"] is not None]
    if len(have) < 2:
        return f"Onsets found for {len(have)} of {len(lines)} values of {label} in the rpm range."
    values, onsets = zip(*have)
    slope = np.polyfit(values, onsets, 1)[0]
    return (f"Onsets found for {len(have)} of {len(lines)} values of {label}; the onset moves from "
            f"{onsets[0]:g} to {onsets[-1]:g} rpm as {label.split(' ')[0]} goes from {values[0]:g} to "
            f"{values[-1]:g} (least-squares slope {slope:+.3g} rpm per unit). No published values to compare in "
            "the excerpt.")
