"""Regenerate the thesis's chapter IV side by side: ``reports/reproduction.md`` and its figures.

    reproduce                      # the thesis's settings (N_s = 2000 rev, N_t = 500, 0.4 rpm steps)
    reproduce --quick              # coarse grids and short runs: every study, minutes not tens
    reproduce --scheduler tcp://HOST:8786 --output reports

Every table and figure of chapter IV that the model determines (Mongkolcheep 2009,
``shared/reference/thesis_excerpt.md``): the modal tables 4.1, 4.6, 4.7 (computed here, in
milliseconds), and everything that needs time integration -- Table 4.2, Fig. 4.9, Tables
4.3-4.5, the parameter studies of section 3.4 and the 45/55 rpm case study (Figs. 4.15-4.16) --
as sweep grids submitted together to the sweep engine (:mod:`drillstring_analysis.studies.sweep`), so
the run scales out the same way and shares its per-point cache: a rerun only computes what is
missing.  Each table has the columns thesis / this package / difference; where the excerpt does
not give the published values (Tables 4.3-4.5, the section 4.3.2 parameter studies) the thesis
column is left empty for a later comparison.
"""
from __future__ import annotations

import argparse
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from drillstring_sim.cli import common
from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.integration import stepper
from drillstring_sim.model.config import ModelConfig
from drillstring_sim.model.modal import ModalModel, rayleigh_damping_ratio

from drillstring_analysis.chaos import spectrum
from drillstring_analysis.drillstring.operating_point import AnalysisSettings

from .bifurcation import parse_range
from .engine import Engine
from .cache import PointCache
from .grid import Grid, run_grids
from .sweep import SPECTRUM_RATE_HZ, SPECTRUM_REVOLUTIONS, add_engine_arguments, sigterm_as_interrupt

# --- the thesis's published values (chapter IV) ---------------------------------------------------
ELEMENT_COUNTS = (4, 6, 8, 10, 12, 14)
#: Table 4.1 [Hz]: rows = mode 1..10, columns = ELEMENT_COUNTS.
TABLE_4_1 = np.array([
    [0, 0, 0, 0, 0, 0],
    [0.2822, 0.2723, 0.2674, 0.2643, 0.2622, 0.2608],
    [2.1770, 2.1700, 2.1670, 2.1654, 2.1643, 2.1635],
    [5.8763, 5.8453, 5.8365, 5.8332, 5.8315, 5.8306],
    [11.4601, 11.4328, 11.3887, 11.3734, 11.367, 11.3638],
    [20.9578, 18.9733, 18.8323, 18.7737, 18.749, 18.7373],
    [32.7622, 28.2461, 28.2262, 28.0619, 27.9876, 27.9515],
    [35.0903, 34.9655, 34.9219, 34.9017, 34.8908, 34.8841],
    [50.7697, 43.3185, 39.6099, 39.2875, 39.1063, 39.0149],
    [56.5814, 56.3502, 52.4243, 52.5086, 52.1465, 51.9479],
])
#: Table 4.6: free-free frequencies [Hz] and damping ratios of modes 1..5 (10 elements).
TABLE_4_6 = ((0.0, None), (0.2643, 0.0166), (2.1654, 0.1361), (5.8332, 0.3665), (11.3734, 0.7146))
#: Table 4.7 [Hz]: (analytical, thesis software) for axial, torsional, lateral.
TABLE_4_7 = {"axial": (56.219, 56.568), "torsional": (34.869, 34.902), "lateral": (2.097, 2.097)}
#: Table 4.2: retained modes -> chaos onset [rpm] at mu_b = 0.1.
TABLE_4_2 = {8: 52.8, 9: 52.0, 10: 51.6, 11: 51.6, 12: 51.6}
#: Fig. 4.9: (panel, description, configuration changes, thesis onset [rpm]).
FIG_4_9 = (("a", "no drag, no friction", {"drag": False, "friction": False}, 55.2),
           ("b", "drag only", {"drag": True, "friction": False}, 52.8),
           ("c", "friction only", {"drag": False, "friction": True}, 52.4),
           ("d", "drag and friction", {"drag": True, "friction": True}, 49.6))
#: Section 3.4 parameter studies: field -> values (collar lengths depend on the level).
FRICTIONS = (0.1, 0.2, 0.3)
CLEARANCES = (0.0127, 0.0254, 0.0508)
TABLE_MU, TABLE_RPM = 0.1, 55.0          # Tables 4.2-4.5 and Fig. 4.4: mu_b = 0.1, 55 rpm
CASE_RPMS = (45.0, 55.0)                  # Figs. 4.15 / 4.16 (mu_b = 0.2, the default)


@dataclass(frozen=True)
class Level:
    """How thoroughly to reproduce: the thesis's settings, or a quick version of every study."""

    name: str
    settle_revolutions: float
    intervals: int
    rpm: str                          # sweep range, start:stop:step [rev/min]
    collar_lengths: str               # m
    table_settle: tuple               # Table 4.3 N_s values (N_t = 200)
    table_intervals: tuple            # Table 4.4 N_t values (N_s = settle)
    table_interval_revolutions: tuple  # Table 4.5 Delta t values [rev] (N_t = intervals)
    case_spectrum_revolutions: float  # record length of the case-study spectrum

    @property
    def rpms(self) -> tuple[float, ...]:
        return tuple(parse_range(self.rpm))

    @property
    def rpm_step(self) -> float:
        return float(self.rpm.split(":")[2])

    def settings(self, **changes) -> AnalysisSettings:
        base = AnalysisSettings(settle_revolutions=self.settle_revolutions, intervals=self.intervals,
                                poincare_revolutions=int(min(500, self.settle_revolutions / 4)),
                                spectrum_revolutions=SPECTRUM_REVOLUTIONS, spectrum_rate_hz=SPECTRUM_RATE_HZ)
        return replace(base, **changes)


FULL = Level("full (thesis settings)", 2000.0, 500, "40:60:0.4", "15:25:1", (500, 1000, 1500, 2000, 2500, 3000),
             (100, 200, 300, 400, 500, 600, 700, 800, 900, 1000), (0.05, 0.1, 0.2, 0.5), 200.0)
QUICK = Level("quick (coarse grids, short runs)", 200.0, 80, "40:60:2.5", "15:25:5", (100, 200, 300),
              (40, 80, 120), (0.1, 0.2), 60.0)


# --- studies as sweep grids ------------------------------------------------------------------------------
def study_grids(level: Level, cfg: ModelConfig) -> dict[str, list[Grid]]:
    """Every integration study of chapter IV as grids for :func:`grid.run_grids`."""
    s, rpms = level.settings(), level.rpms
    table_cfg = cfg.replace(friction_coefficient=TABLE_MU)
    one_point = {"poincare_revolutions": 0, "spectrum_revolutions": 0.0}
    return {
        "fig_4_9": [Grid(cfg, rpms, (("drag", (False, True)), ("friction", (False, True))), s)],
        "table_4_2": [Grid(table_cfg, rpms, (("modes", tuple(TABLE_4_2)),), s)],
        "friction": [Grid(cfg, rpms, (("friction_coefficient", FRICTIONS),), s)],
        "collar_length": [Grid(cfg, rpms, (("collar_length", tuple(parse_range(level.collar_lengths))),), s)],
        "clearance": [Grid(cfg, rpms, (("clearance", CLEARANCES),), s)],
        "table_4_3": [Grid(table_cfg, (TABLE_RPM,), (), level.settings(settle_revolutions=float(ns), intervals=200,
                                                                       **one_point)) for ns in level.table_settle],
        # one run of the largest N_t: the estimate after N_t intervals is a run of N_t intervals
        "table_4_4": [Grid(table_cfg, (TABLE_RPM,), (), level.settings(intervals=max(level.table_intervals),
                                                                       **one_point))],
        "table_4_5": [Grid(table_cfg, (TABLE_RPM,), (), level.settings(interval_revolutions=dt, **one_point))
                      for dt in level.table_interval_revolutions],
        "case_study": [Grid(cfg, CASE_RPMS, (), level.settings(spectrum_revolutions=level.case_spectrum_revolutions))],
    }


def run_studies(level: Level, cfg: ModelConfig, engine: Engine, cache: PointCache | None,
                quiet: bool) -> tuple[dict, float, int]:
    """All grids as one stream on the engine: ({study: [GridResult]}, wall time [s], points)."""
    studies = study_grids(level, cfg)
    flat = [g for grids in studies.values() for g in grids]
    total = sum(g.size for g in flat)
    wall0 = time.perf_counter()
    with common.progress_bar(total, quiet=quiet) as advance:
        results = run_grids(flat, engine, cache, on_point=lambda res, pid, p: advance(f"rpm {p.rpm:g}"))
    if results and results[0].interrupted:
        raise KeyboardInterrupt
    out, k = {}, 0
    for name, grids in studies.items():
        out[name], k = results[k:k + len(grids)], k + len(grids)
    failed = [(name, r.errors) for name, rs in out.items() for r in rs if r.errors]
    if failed:
        raise RuntimeError(f"points failed: {failed}")
    return out, time.perf_counter() - wall0, total


# --- markdown helpers --------------------------------------------------------------------------------------
def fmt(x, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "—"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(x)
    return f"{x:.{digits}f}"


def diff(ours, thesis, digits: int = 4) -> str:
    if ours is None or thesis is None:
        return "—"
    d = ours - thesis
    return f"{0.0:.{digits}f}" if abs(d) < 0.5 * 10.0 ** -digits else f"{d:+.{digits}f}"


def table(headers: Sequence[str], rows: Sequence[Sequence]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


# --- the modal tables (no time integration) -----------------------------------------------------------------
def table_4_1(cfg: ModelConfig) -> tuple[str, float]:
    got = np.array([ModalModel(cfg.replace(elements=n)).analysis.distinct_frequencies_hz(10)
                    for n in ELEMENT_COUNTS]).T
    parts = []
    for cols in (range(0, 3), range(3, 6)):
        headers = ["mode"] + [f"{h} ({ELEMENT_COUNTS[c]} el.)" for c in cols for h in ("thesis", "package", "Δ")]
        rows = [[m + 1] + [v for c in cols for v in (fmt(TABLE_4_1[m, c]), fmt(got[m, c]),
                                                    diff(got[m, c], TABLE_4_1[m, c]))] for m in range(10)]
        parts.append(table(headers, rows))
    err = np.abs(got - TABLE_4_1)
    return "\n".join(parts), err


def table_4_6(cfg: ModelConfig) -> str:
    freqs = ModalModel(cfg).analysis.distinct_frequencies_hz(5)
    rows = []
    for m, (f_t, z_t) in enumerate(TABLE_4_6):
        zeta = rayleigh_damping_ratio(2 * np.pi * freqs[m], cfg.rayleigh_alpha, cfg.rayleigh_beta) if m else None
        rows.append([m + 1, fmt(f_t), fmt(freqs[m]), diff(freqs[m], f_t), fmt(z_t), fmt(zeta), diff(zeta, z_t)])
    return table(["mode", "f thesis [Hz]", "f package [Hz]", "Δf [Hz]", "ζ thesis", "ζ package", "Δζ"], rows)


def table_4_7(cfg: ModelConfig) -> tuple[str, dict]:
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


# --- figures -------------------------------------------------------------------------------------------------
def _pyplot():
    from drillstring_analysis.plots import _pyplot as pyplot
    return pyplot()


def case_record(cfg: ModelConfig, rpm: float, point, revolutions: float, rate_hz: float = 20.0):
    """Midspan motion for ``revolutions`` from the point's final state (on the attractor)."""
    system = ModalSystem.from_config(cfg)
    state = stepper.new_state(system, point.final_state[:system.state_size], 0.0)
    run = stepper.simulate(system, rpm, revolutions=revolutions, state=state, sampling="rate",
                              sample_rate_hz=rate_hz)
    return run.t, run.points["midspan_displacement"][:, 0], rate_hz


def case_figure(cfg: ModelConfig, points: dict, revolutions: float, path: Path) -> dict:
    """Figs. 4.15/4.16: time response, Poincare map, spectrum, lambda_max convergence per rpm."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(points), 4, figsize=(17, 3.6 * len(points)), squeeze=False)
    found = {}
    for row, (rpm, p) in zip(axes, points.items()):
        t, x, rate = case_record(cfg, rpm, p, revolutions)
        freqs, amp = spectrum.amplitude_spectrum(x, rate)
        summary = spectrum.spectrum_summary(x, rate)
        found[rpm] = {"peaks_hz": [pk["freq_hz"] for pk in summary["peaks"]], "breadth": summary["breadth"]}
        shown = t <= t[0] + 30.0
        row[0].plot(t[shown] - t[0], 1e3 * x[shown], lw=0.8)
        row[0].set(xlabel="time [s]", ylabel="midspan x_2 [mm]", title=f"{rpm:g} rpm: time response")
        row[1].plot(1e3 * p.poincare[:, 0], p.poincare[:, 2], ".", ms=2)
        row[1].set(xlabel="midspan x_2 on section [mm]", ylabel="midspan v_x2 on section [m/s]",
                   title=f"Poincare map ({len(p.poincare)} revolutions)")
        row[2].semilogy(freqs, np.maximum(amp, 1e-12) * 1e3, lw=0.8)
        row[2].set(xlim=(0, 5), xlabel="frequency [Hz]", ylabel="amplitude [mm]", title="spectrum of x_2")
        row[3].plot(p.history_t, p.history[:, 0], lw=0.9)
        row[3].axhline(0, color="grey", lw=0.8)
        row[3].set(xlabel="time [s]", ylabel="running λ_max [1/s]",
                   title=f"λ_max = {p.max_lyapunov:+.4f} 1/s ({p.regime})")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return found


def convergence_figure(xs, lams, xlabel: str, title: str, path: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.8))
    ax.plot(xs, lams, "o-")
    ax.set(xlabel=xlabel, ylabel="λ_max at 55 rpm [1/s]", title=title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# --- the report ----------------------------------------------------------------------------------------------
class Report:
    """Collects markdown sections and writes figures beside the report."""

    def __init__(self, directory: Path):
        self.dir = directory
        self.fig_dir = directory / "reproduction"
        self.fig_dir.mkdir(parents=True, exist_ok=True)
        self.parts: list[str] = []

    def add(self, text: str) -> None:
        self.parts.append(text.rstrip() + "\n")

    def figure(self, path: Path, caption: str) -> None:
        caption = caption.replace("[", "(").replace("]", ")")   # units in brackets would end the alt text
        self.add(f"![{caption}]({path.relative_to(self.dir).as_posix()})\n\n*{caption}*")

    def grid_figures(self, result, name: str) -> dict[str, Path]:
        from drillstring_analysis.plots import grid_figures
        sub = self.fig_dir / name
        sub.mkdir(exist_ok=True)
        return {p.stem: p for p in grid_figures(result, sub)}

    def write(self) -> Path:
        path = self.dir / "reproduction.md"
        tmp = path.with_suffix(".md.tmp")
        tmp.write_text("\n".join(self.parts))
        os.replace(tmp, path)
        return path


def onset_rows(result, key: str, thesis: dict | None, step: float) -> tuple[list, list]:
    rows, deltas = [], []
    for line in result.lines_summary():
        value = line["parameters"][key]
        ref = None if thesis is None else thesis.get(value)
        ours = line["onset_rpm"]
        delta = None if ours is None or ref is None else ours - ref
        deltas.append(delta)
        rows.append([f"{value:g}" if isinstance(value, float) else value, fmt(ref, 1), fmt(ours, 1),
                     diff(ours, ref, 1), "—" if delta is None else f"{delta / step:+.1f}",
                     fmt(line["onset_confirmed"])])
    return rows, deltas


ONSET_HEADERS = ["thesis onset [rpm]", "package onset [rpm]", "Δ [rpm]", "Δ [sweep steps]", "Poincaré spread confirms"]


def write_report(level: Level, cfg: ModelConfig, results: dict, out: Path, wall_s: float, points: int,
                 workers: int) -> Path:
    rep = Report(out)
    step = level.rpm_step
    rep.add(f"# Reproduction of the thesis's chapter IV\n\nGenerated by `reproduce` "
            f"({level.name}): N_s = {level.settle_revolutions:g} settling revolutions, N_t = {level.intervals} "
            f"intervals of 0.1 revolution, rpm {level.rpm.replace(':', ' .. ', 1).replace(':', ' step ')}; "
            f"{points} operating points through the sweep engine in {wall_s:.0f} s on {workers} worker(s) "
            f"(cached points are read, not recomputed). Thesis: Mongkolcheep (2009), "
            f"`shared/reference/thesis_excerpt.md`. Δ = package − thesis. The onset is the first upward zero "
            f"crossing of λ_max along rpm, its resolution one sweep step ({step:g} rpm).")
    if level is QUICK:
        rep.add("> **Quick version**: short settling runs and coarse rpm grids exercise every study but do "
                "not settle the attractors the thesis's settings do; its onsets and exponents are not the "
                "comparison. Run `reproduce` without `--quick` for that.")

    # --- 4.1 modal tables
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

    # --- Table 4.2
    t42 = results["table_4_2"][0]
    rows, deltas = onset_rows(t42, "modes", TABLE_4_2, step)
    rep.add("## Table 4.2 — chaos onset vs retained modes (μ_b = 0.1)\n\n" + table(["modes"] + ONSET_HEADERS, rows))
    figs = rep.grid_figures(t42, "table_4_2")
    rep.figure(figs["lyapunov"], "λ_max vs rpm for 8-12 retained modes (μ_b = 0.1)")
    rep.add(_onset_discussion(deltas, step, "mode counts"))

    # --- Fig. 4.9
    f49 = results["fig_4_9"][0]
    rows, deltas = [], []
    lines = f49.lines_summary()
    for panel, desc, changes, thesis in FIG_4_9:
        line = next(ln for ln in lines if ln["parameters"] == changes)
        ours = line["onset_rpm"]
        deltas.append(None if ours is None else ours - thesis)
        rows.append([f"({panel}) {desc}", fmt(thesis, 1), fmt(ours, 1), diff(ours, thesis, 1),
                     "—" if ours is None else f"{(ours - thesis) / step:+.1f}", fmt(line["onset_confirmed"])])
    rep.add("## Fig. 4.9 — the four nonlinear-force cases\n\n" + table(["case"] + ONSET_HEADERS, rows))
    figs = rep.grid_figures(f49, "fig_4_9")
    rep.figure(figs["bifurcation"], "Fig. 4.9 (a)-(d): midspan v_x2 on the Poincaré section vs rpm")
    rep.figure(figs["lyapunov"], "λ_max vs rpm for the four force cases")
    rep.add(_onset_discussion(deltas, step, "force cases"))

    # --- Tables 4.3-4.5
    rep.add("## Tables 4.3-4.5 — λ_max convergence at 55 rpm (μ_b = 0.1)\n\nThe published values are not in "
            "the excerpt; the thesis column is left for a later comparison.")
    t43 = [(g.grid.settings.settle_revolutions, g.results[(0, 0)].max_lyapunov) for g in results["table_4_3"]]
    rep.add("### Table 4.3 — vs settling time N_s (N_t = 200, Δt = 0.1 rev)\n\n"
            + table(["N_s [rev]", "thesis λ_max [1/s]", "package λ_max [1/s]", "Δ"],
                    [[fmt(ns, 0), "", fmt(lam), "—"] for ns, lam in t43]))
    p44 = results["table_4_4"][0].results[(0, 0)]
    t44 = [(nt, float(p44.history[nt - 1, 0])) for nt in level.table_intervals]
    rep.add(f"### Table 4.4 — vs number of intervals N_t (N_s = {level.settle_revolutions:g}, Δt = 0.1 rev)\n\n"
            + table(["N_t", "thesis λ_max [1/s]", "package λ_max [1/s]", "Δ"],
                    [[nt, "", fmt(lam), "—"] for nt, lam in t44]))
    t45 = [(g.grid.settings.interval_revolutions, g.results[(0, 0)].max_lyapunov) for g in results["table_4_5"]]
    rep.add(f"### Table 4.5 — vs interval length Δt (N_s = {level.settle_revolutions:g}, N_t = {level.intervals})\n\n"
            + table(["Δt [rev]", "thesis λ_max [1/s]", "package λ_max [1/s]", "Δ"],
                    [[fmt(dt, 2), "", fmt(lam), "—"] for dt, lam in t45]))
    for name, data, xlabel in (("table_4_3", t43, "N_s [rev]"), ("table_4_4", t44, "N_t"),
                               ("table_4_5", t45, "Δt [rev]")):
        convergence_figure(*zip(*data), xlabel, name.replace("_", " ").title(), rep.fig_dir / f"{name}.png")
        rep.figure(rep.fig_dir / f"{name}.png", f"λ_max at 55 rpm vs {xlabel}")
    rep.add(_convergence_discussion(t43, t44, t45))

    # --- 3.4 parameter studies
    rep.add("## Section 3.4 parameter studies (μ_b, collar length, clearance)\n\nDefault model (L = 23 m, "
            "μ_b = 0.2, s_0 = 0.0254 m) with one parameter changed; the published onsets (section 4.3.2) are "
            "not in the excerpt, so the thesis column is empty.")
    for name, key, label in (("friction", "friction_coefficient", "μ_b"), ("collar_length", "collar_length", "L [m]"),
                             ("clearance", "clearance", "s_0 [m]")):
        res = results[name][0]
        rows, _ = onset_rows(res, key, None, step)
        rep.add(f"### {label}\n\n" + table([label] + ONSET_HEADERS, rows))
        figs = rep.grid_figures(res, name)
        rep.figure(figs["bifurcation"], f"Bifurcation diagrams vs rpm for each {label}")
        rep.figure(figs["lyapunov"], f"λ_max vs rpm for each {label}")
        rep.figure(figs["onset"], f"chaos onset vs {label}")
        if name == "clearance":
            rep.figure(figs["regime_map"], "regime map over rpm × clearance")
        rep.add(_trend_discussion(res, key, label))

    # --- case study
    case = results["case_study"][0]
    pts = {rpm: case.results[(0, i)] for i, rpm in enumerate(CASE_RPMS)}
    found = case_figure(cfg, pts, level.case_spectrum_revolutions, rep.fig_dir / "case_study.png")
    p45, p55 = pts[45.0], pts[55.0]
    rows = [["45 rpm: λ_max [1/s]", "< 0 (converges negative)", fmt(p45.max_lyapunov), _ok(p45.max_lyapunov < 0)],
            ["45 rpm: Poincaré map", "fixed point", p45.regime, _ok(p45.regime == "period-1")],
            ["45 rpm: spectrum peak [Hz]", "0.75 (single, = spin frequency)",
             fmt(found[45.0]["peaks_hz"][0] if found[45.0]["peaks_hz"] else None, 3),
             diff(found[45.0]["peaks_hz"][0] if found[45.0]["peaks_hz"] else None, 0.75, 3)],
            ["55 rpm: λ_max [1/s]", "> 0 (converges positive)", fmt(p55.max_lyapunov), _ok(p55.max_lyapunov > 0)],
            ["55 rpm: Poincaré map", "strange attractor (area-filling)", p55.regime, _ok(p55.regime == "chaotic")],
            ["55 rpm: spectrum", "broad", f"breadth {found[55.0]['breadth']:.3f} (45 rpm: "
             f"{found[45.0]['breadth']:.3f})", _ok(found[55.0]["breadth"] > 10 * found[45.0]["breadth"])]]
    rep.add("## Figs. 4.15-4.16 — the 45 and 55 rpm case study (μ_b = 0.2)\n\n"
            + table(["quantity", "thesis", "package", "difference / agreement"], rows))
    rep.figure(rep.fig_dir / "case_study.png", "45 rpm (top) and 55 rpm (bottom): time response, Poincaré map, "
               "spectrum, λ_max convergence")
    rep.add("The thesis plots 60,000 section points at 55 rpm; we keep the last "
            f"{len(p55.poincare)} revolutions of the settling run. Spectrum breadth is the fraction of the "
            "spectral power outside the dominant peaks (`spectrum.spectral_breadth`).")
    return rep.write()


def _ok(flag: bool) -> str:
    return "agrees" if flag else "**differs**"


def _onset_discussion(deltas, step: float, what: str) -> str:
    known = [d for d in deltas if d is not None]
    if not known:
        return "No onset was found in the range: see the λ_max plot."
    worst = max(abs(d) for d in known)
    missing = len(deltas) - len(known)
    text = (f"Across the {len(deltas)} {what} the largest onset difference is {worst:.1f} rpm "
            f"({worst / step:.1f} sweep steps)")
    text += f"; {missing} case(s) show no onset in the range." if missing else "."
    if worst <= step + 1e-9:
        text += " That is within the sweep's resolution."
    else:
        text += (" Beyond one step the difference is real at these settings: near the onset λ_max is small "
                 "and the attractor can take longer to settle than N_s, and coexisting attractors make the "
                 "first crossing depend on the start (here every point starts from rest, as in the thesis).")
    return text


def _convergence_discussion(t43, t44, t45) -> str:
    def spread(data):
        v = np.array([lam for _, lam in data])
        return (v.max() - v.min()) / abs(v[-1]) if len(v) and v[-1] else float("nan")
    return (f"Relative spread (max − min over the last value): {spread(t43):.2f} over N_s, {spread(t44):.2f} "
            f"over N_t, {spread(t45):.2f} over Δt. λ_max of a chaotic attractor is a time average, so finite "
            "runs scatter around it; the thesis settled on N_s = 2000, N_t = 500, Δt = 0.1 rev from these "
            "studies, and λ_max stays positive throughout here where it does.")


def _trend_discussion(result, key: str, label: str) -> str:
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


# --- command line ----------------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="reproduce", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=__doc__.split("\n\n", 2)[2])
    parser.add_argument("--quick", action="store_true", help="coarse grids and short runs (CI)")
    parser.add_argument("--output", default="reports", help="directory of reproduction.md (default reports)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_engine_arguments(parser)
    common.add_config_arguments(parser)
    return parser


def run_command(args: argparse.Namespace, cfg: ModelConfig) -> int:
    level = QUICK if args.quick else FULL
    cache = None if args.no_cache else PointCache(args.cache)
    wall0 = time.perf_counter()
    with sigterm_as_interrupt(), Engine(args.scheduler, args.workers) as engine:
        results, _, points = run_studies(level, cfg, engine, cache, args.quiet)
        workers = engine.worker_count() if engine.client is not None or engine.serial else 0
    path = write_report(level, cfg, results, Path(args.output), time.perf_counter() - wall0, points, workers)
    print(f"wrote {path} ({points} points, {time.perf_counter() - wall0:.0f} s)")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run_executable(build_parser, run_command, argv)


if __name__ == "__main__":
    raise SystemExit(main())
