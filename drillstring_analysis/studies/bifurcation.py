"""Bifurcation sweeps over rpm or any model parameter (library; the executable is
:mod:`drillstring_analysis.cli.bifurcation`).

At every value the model settles, the once-per-revolution midspan transverse velocity is
collected (what the thesis's bifurcation diagrams plot), lambda_max is estimated and the
regime classified (:mod:`drillstring_analysis.drillstring.operating_point`).

The unit of work is one point: :func:`drillstring_analysis.drillstring.operating_point.analyse_point`
``(cfg, rpm, settings) -> PointResult``, a plain top-level function, so any executor that
pickles its arguments can run it.  :meth:`SweepSpec.jobs` gives the ``(cfg, rpm, settings)``
of every point.

Starts: ``independent`` (default, every point from rest, which is what reproduces the thesis's
onsets) runs the points as independent jobs on the parallel engine
(:class:`drillstring_analysis.studies.engine.Engine`: a Dask LocalCluster by default, or an existing
cluster), or on any ``concurrent.futures.Executor`` given;
``up``/``down`` is continuation: each point starts from the previous point's final state,
sweeping in that direction -- several attractors can coexist, and the two directions can
differ (hysteresis).  Both run on :func:`drillstring_analysis.studies.continuation.run_chains`
(a continuation is one chain, here in this process; a point from rest a chain of one), the one
continuation that ``sweep``'s grids use too.

The chaos onset (:func:`find_onset`) is the first zero crossing of lambda_max in increasing
parameter order (the first value with lambda_max > 0 preceded by one with lambda_max <= 0),
cross-checked with the Poincare spread at that value (``confirmed``).
"""
from __future__ import annotations

import json
import time
from concurrent.futures import Executor, as_completed
from dataclasses import dataclass
from typing import Callable, NamedTuple, Sequence

import numpy as np

from drillstring_sim.model.config import ModelConfig, coerce_field, field_names

from drillstring_analysis.drillstring.operating_point import AnalysisSettings, PointResult, analyse_point

from .continuation import run_chains, visit_order
from .engine import Engine, PointTask, default_workers

__all__ = ["SPREAD_CONFIRM", "START_CHOICES", "PointJob", "Onset", "SweepSpec", "SweepResult",
           "parse_range", "find_onset", "run_sweep", "run_on_engine", "run_independent", "chain_members",
           "default_workers", "diagram_points", "write_output"]

#: A Poincare cloud counts as spread (confirming chaos) above this relative scatter.
SPREAD_CONFIRM = 1e-3
#: How the points of a sweep start: from rest, or continuation in increasing/decreasing order.
START_CHOICES = ("independent", "up", "down")

#: ``progress(done, total, value, point)``: called in the caller's process as points finish.
Progress = Callable[[int, int, float, PointResult], None]


def parse_range(text: str, name: str = "--rpm") -> list[float]:
    """Values of a sweep from text.

    Parameters
    ----------
    text : str
        ``"start:stop:step"`` (inclusive of ``stop`` when it is hit, values rounded to 12
        decimals so ``40:60:0.4`` gives 45.2, not 45.199999999999996) or a comma list.
    name : str
        Option named in the error message.

    Returns
    -------
    list of float
        The values, in the given order (same unit as the text).
    """
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            if not step > 0 or stop < start:
                raise ValueError("need step > 0 and stop >= start")
            count = int(np.floor((stop - start) / step + 1e-9)) + 1
            return [round(start + i * step, 12) for i in range(count)]
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError as err:
        raise ValueError(f"{name}: expected start:stop:step or a comma list, got {text!r} ({err})") from None


class PointJob(NamedTuple):
    """Arguments of :func:`analyse_point` for one sweep point (picklable)."""

    cfg: ModelConfig
    rpm: float                 # rev/min
    settings: AnalysisSettings


class Onset(NamedTuple):
    """Chaos onset of a sweep: the parameter value (``None``: no upward crossing) and whether
    the Poincare spread there confirms chaos."""

    value: float | None
    confirmed: bool


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep.

    Attributes
    ----------
    cfg : ModelConfig
        The model; ``param`` is replaced in it at every point unless it is ``"rpm"``.
    param : str
        ``"rpm"`` or a :class:`ModelConfig` field name.
    values : tuple of float
        Values of ``param`` (rev/min for rpm, else the field's SI unit).
    rpm : float
        Spindle speed held while sweeping another parameter [rev/min].
    settings : AnalysisSettings
        How each point is analysed.
    start : str
        One of :data:`START_CHOICES`.
    """

    cfg: ModelConfig
    param: str
    values: tuple[float, ...]
    rpm: float = 55.0
    settings: AnalysisSettings = AnalysisSettings()
    start: str = "independent"

    def __post_init__(self) -> None:
        if self.param != "rpm" and self.param not in field_names():
            raise ValueError(f"--param: unknown parameter {self.param!r}")
        if self.start not in START_CHOICES:
            raise ValueError(f"--start: must be one of {', '.join(START_CHOICES)}")
        if not self.values:
            raise ValueError("values: the sweep is empty")

    def point(self, value: float) -> tuple[ModelConfig, float]:
        """(configuration, rpm [rev/min]) at one sweep value."""
        if self.param == "rpm":
            return self.cfg, float(value)
        return self.cfg.replace(**{self.param: coerce_field(self.param, value)}), self.rpm

    def job(self, value: float) -> PointJob:
        """The :func:`analyse_point` arguments at one sweep value."""
        cfg, rpm = self.point(value)
        return PointJob(cfg, rpm, self.settings)

    def jobs(self) -> list[PointJob]:
        """One job per value, in the order of :attr:`values`."""
        return [self.job(v) for v in self.values]


def find_onset(values: Sequence[float], max_lyapunov: Sequence[float],
               poincare_spread: Sequence[float]) -> Onset:
    """First upward zero crossing of lambda_max in increasing parameter order.

    Parameters
    ----------
    values : sequence of float
        Parameter values, any order.
    max_lyapunov : sequence of float
        lambda_max at each value [1/s]; ``<= 0`` counts as not chaotic.
    poincare_spread : sequence of float
        Relative scatter of the Poincare section at each value (dimensionless); the onset is
        confirmed when it exceeds :data:`SPREAD_CONFIRM`.
    """
    order = np.argsort(np.asarray(values, dtype=float), kind="stable")
    lam = np.asarray(max_lyapunov, dtype=float)[order]
    for i in range(1, len(order)):
        if lam[i - 1] <= 0.0 < lam[i]:
            j = order[i]
            return Onset(float(values[j]), bool(poincare_spread[j] > SPREAD_CONFIRM))
    return Onset(None, False)


@dataclass
class SweepResult:
    """Points of a sweep, in the order of ``spec.values``; ``wall_time_s`` [s]."""

    spec: SweepSpec
    points: list[PointResult]
    wall_time_s: float

    @property
    def values(self) -> np.ndarray:
        return np.array(self.spec.values, dtype=float)

    @property
    def max_lyapunov(self) -> np.ndarray:
        """lambda_max per point [1/s]."""
        return np.array([p.max_lyapunov for p in self.points])

    def onset(self) -> Onset:
        """See :func:`find_onset`."""
        return find_onset(self.spec.values, self.max_lyapunov, [p.poincare_spread for p in self.points])

    def summary(self) -> dict:
        """JSON-friendly: ``param``, ``onset_rpm`` (or ``onset_value`` and the held ``rpm``),
        ``onset_confirmed``, ``start``, ``wall_time_s`` and one brief per point."""
        onset, confirmed = self.onset()
        key = "onset_rpm" if self.spec.param == "rpm" else "onset_value"
        out = {"param": self.spec.param, key: onset, "onset_confirmed": confirmed,
               "start": self.spec.start, "wall_time_s": self.wall_time_s,
               "points": [{self.spec.param: v, **_point_brief(p)} for v, p in zip(self.spec.values, self.points)]}
        if key != "onset_rpm":
            out["onset_rpm"] = None
            out["rpm"] = self.spec.rpm
        return out


def _point_brief(p: PointResult) -> dict:
    s = p.summary()
    return {k: s[k] for k in ("rpm", "max_lyapunov", "regime", "period", "poincare_spread",
                              "contact_fraction", "converged")}


def run_sweep(spec: SweepSpec, workers: int | None = None, progress: Progress | None = None,
              executor: Executor | None = None, engine: Engine | None = None) -> SweepResult:
    """Run every point of ``spec``.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    workers : int, optional
        Worker processes of the engine's LocalCluster for independent starts (default:
        :func:`default_workers`; 1 runs in this process).  Ignored when ``executor`` or
        ``engine`` is given.
    progress : callable, optional
        ``progress(done, total, value, point)`` as points finish.
    executor : concurrent.futures.Executor, optional
        Where independent points run instead (e.g. a thread pool).
    engine : Engine, optional
        A running engine (e.g. on an existing Dask cluster) for independent points.

    Returns
    -------
    SweepResult
    """
    wall0 = time.perf_counter()
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise ValueError(f"--workers: must be >= 1, got {workers}")
    if executor is not None and spec.start == "independent":
        points = run_independent(spec, executor, progress)
    elif engine is not None and spec.start == "independent":
        points = run_on_engine(spec, engine, progress)
    else:   # a continuation (one chain) runs here, one point after the other
        serial = workers == 1 or len(spec.values) == 1 or spec.start != "independent"
        with Engine(workers=0 if serial else workers) as local:
            points = run_on_engine(spec, local, progress)
    return SweepResult(spec, points, time.perf_counter() - wall0)


def chain_members(spec: SweepSpec) -> dict[int, list[int]]:
    """The value indices of each chain of :func:`.continuation.run_chains`: one chain per value
    (from rest), or one through all values in increasing (``start="up"``) or decreasing
    (``"down"``) order."""
    if spec.start == "independent":
        return {i: [i] for i in range(len(spec.values))}
    return {0: visit_order(spec.values, spec.start)}


def run_on_engine(spec: SweepSpec, engine: Engine, progress: Progress | None = None) -> list[PointResult]:
    """Every point on the engine, from rest or along the continuation (each point from the
    previous point's final state); results in the order of the values.  A failed point raises."""
    results: list[PointResult | None] = [None] * len(spec.values)
    jobs, members = spec.jobs(), chain_members(spec)

    def accept(cid, pos, key, point, from_cache):
        if isinstance(point, Exception):
            raise point
        i = members[cid][pos]
        results[i] = point
        _report(progress, i, results, spec)

    if run_chains({cid: [PointTask(*jobs[i]) for i in idx] for cid, idx in members.items()}, engine, accept):
        raise KeyboardInterrupt
    return results  # type: ignore[return-value]


def run_independent(spec: SweepSpec, executor: Executor, progress: Progress | None = None
                    ) -> list[PointResult]:
    """Every point from rest, submitted to ``executor``; results in the order of the values."""
    results: list[PointResult | None] = [None] * len(spec.values)
    futures = {executor.submit(analyse_point, *job): i for i, job in enumerate(spec.jobs())}
    for fut in as_completed(futures):
        i = futures[fut]
        results[i] = fut.result()
        _report(progress, i, results, spec)
    return results  # type: ignore[return-value]


def _report(progress: Progress | None, i: int, results: list, spec: SweepSpec) -> None:
    if progress is not None:
        progress(sum(r is not None for r in results), len(results), spec.values[i], results[i])


# --- output ------------------------------------------------------------------------------------
def diagram_points(result: SweepResult, column: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """(parameter values, section values) for a scatter plot; column 2 = midspan vx [m/s]."""
    xs, ys = [], []
    for v, p in zip(result.spec.values, result.points):
        ys.append(p.poincare[:, column])
        xs.append(np.full(len(p.poincare), v))
    return (np.concatenate(xs), np.concatenate(ys)) if xs else (np.zeros(0), np.zeros(0))


def write_output(result: SweepResult, path: str) -> None:
    """Write ``result`` to ``path``: ``.npz`` (arrays, configuration JSON and summary) or
    ``.csv`` (one row per Poincare point: value, lambda_max [1/s], regime, vx [m/s])."""
    xs, vx = diagram_points(result)
    if path.endswith(".npz"):
        np.savez_compressed(path, values=result.values, max_lyapunov=result.max_lyapunov,
                            regimes=np.array([p.regime for p in result.points]),
                            diagram_values=xs, diagram_vx=vx,
                            config=result.spec.cfg.to_json(), summary=json.dumps(result.summary()))
    elif path.endswith(".csv"):
        with open(path, "w", encoding="utf-8") as f:
            f.write(f"{result.spec.param},max_lyapunov_per_s,regime,section_vx_m_s\n")
            for v, p in zip(result.spec.values, result.points):
                for s in p.poincare[:, 2]:
                    f.write(f"{v},{p.max_lyapunov},{p.regime},{s}\n")
    else:
        raise ValueError(f"--output: expected a .npz or .csv path, got {path!r}")
