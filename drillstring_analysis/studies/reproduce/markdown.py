"""The report's markdown: numbers, differences, tables, the onset table rows, and the
:class:`Report` that collects the sections and writes the figures beside them."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np

#: The columns of every onset table after its first.
ONSET_HEADERS = ["thesis onset [rpm]", "package onset [rpm]", "Δ [rpm]", "Δ [sweep steps]", "Poincaré spread confirms"]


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


def agreement(flag: bool) -> str:
    return "agrees" if flag else "**differs**"


def onset_row(label, thesis: float | None, line: dict, step: float) -> list:
    """One onset table row: label, thesis, package, difference [rpm] and [sweep steps], and
    whether the Poincare spread confirms (``line``: a ``GridResult.lines_summary`` entry)."""
    ours = line["onset_rpm"]
    delta = None if ours is None or thesis is None else ours - thesis
    return [label, fmt(thesis, 1), fmt(ours, 1), diff(ours, thesis, 1),
            "—" if delta is None else f"{delta / step:+.1f}", fmt(line["onset_confirmed"])]


def onset_rows(result, key: str, thesis: dict | None, step: float) -> tuple[list, list]:
    """The rows of an onset table over one grid parameter ``key`` and their differences [rpm]."""
    rows, deltas = [], []
    for line in result.lines_summary():
        value = line["parameters"][key]
        ref = None if thesis is None else thesis.get(value)
        ours = line["onset_rpm"]
        deltas.append(None if ours is None or ref is None else ours - ref)
        rows.append(onset_row(f"{value:g}" if isinstance(value, float) else value, ref, line, step))
    return rows, deltas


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
