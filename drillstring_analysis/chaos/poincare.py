"""Poincare sections of the spindle-forced drill collar and their classification (section 2.5.2).

The drill collar is forced at the spindle rotation, so the natural section is a fixed spindle
phase: a point is taken each time the unwrapped spindle angle passes ``phase + 2 pi m``
(the stroboscopic map at the forcing period T of the thesis).  :class:`PoincareBuffer`
collects those points online from a sampled simulation; :func:`classify_poincare` tells the
motion from the point set: a finite set of points (period-n, sub-harmonic), a closed curve
(quasi-periodic) or an area-filling cloud (chaotic, "strange attractor", thesis Fig. 4.16b).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist

from . import regimes

TWO_PI = 2.0 * math.pi

#: Default relative tolerance: points closer than this fraction of the orbit's amplitude
#: scale count as the same point.  1 % is about the resolution of a bifurcation diagram;
#: integrator noise (<< 1e-6) and nearly decayed transients lie far below it, while a
#: quasi-periodic or chaotic section spreads over O(1) of the amplitude.
DEFAULT_REL_TOL = 1e-2
#: Longest sub-harmonic period looked for [forcing periods].
DEFAULT_MAX_PERIOD = 8
#: Fewest points to classify at all.
DEFAULT_MIN_POINTS = 32
#: Fewest points per class ``i mod n`` for a period-n check (a centroid of one or two
#: points would make any set look periodic).
MIN_POINTS_PER_CLASS = 3
#: Fewest points for the geometric quasi-periodic/chaotic tests (correlation sum, neighbour
#: divergence need a populated small-scale range).
MIN_GEOMETRY_POINTS = 200
#: Points used by the geometric tests (the most recent ones); bounds their O(M^2) cost.
MAX_GEOMETRY_POINTS = 1500
#: Correlation-sum range fitted for the correlation dimension: pair fractions between these
#: (above the nearest-neighbour scale, below the curvature scale of the set).
CORRELATION_FRACTION_RANGE = (1e-2, 1e-1)
#: Radii sampled in that range.
CORRELATION_RADII = 12
#: Correlation dimension at or above which the set is "area type" (chaotic).  A closed curve
#: gives ~1.0-1.1, the Duffing/Ueda section ~1.5, a filled area ~1.9.
AREA_DIMENSION_THRESHOLD = 1.5
#: Section returns over which nearest neighbours' separation growth is measured.
DIVERGENCE_STEPS = 8
#: Median ln(separation growth) over DIVERGENCE_STEPS at or above which the set is chaotic
#: (neighbours separate by more than e-fold).  On an invariant circle the map is conjugate
#: to a rotation, so neighbours stay neighbours (growth ~0); Henon gives ~3.3.
DIVERGENCE_THRESHOLD = 1.0
#: Band around zero of a supplied largest Lyapunov exponent in which it does not decide [1/s].
DEFAULT_LYAPUNOV_ZERO_TOL = 1e-3
#: Points clustered when counting clusters, and the count at which clustering stops.
MAX_CLUSTER_POINTS = 2000
MAX_CLUSTERS = 100
#: Floor of a column's scale relative to the largest column's (a column that is constant
#: up to noise must not have its noise blown up to O(1)).
REL_COLUMN_FLOOR = 1e-3
#: Absolute floor of every scale (a motionless orbit) [units of the values].
ABS_SCALE_FLOOR = 1e-12


class PoincareBuffer:
    """Bounded ring buffer of Poincare points taken at spindle phase ``phase_rad``.

    ``feed`` takes samples of the *unwrapped* spindle angle (monotonic, rad) and a small
    vector of values (e.g. midspan x, y, vx, vy).  When the angle passes
    ``phase_rad + 2 pi m`` between the previous and the current sample (previous < section
    angle <= current), the values and the time are linearly interpolated in angle to the
    crossing and stored; several crossings between two samples are all stored.  The oldest
    points are dropped beyond ``capacity``.  Bad samples (non-finite, time not increasing,
    angle decreasing, wrong length) are counted in ``rejected_count`` and skipped.
    """

    def __init__(self, capacity: int, phase_rad: float = 0.0):
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.phase_rad = float(phase_rad)
        self.rejected_count = 0
        self._n_values: int | None = None
        self._times = np.zeros(self.capacity)
        self._values: np.ndarray | None = None
        self.clear()

    def clear(self) -> None:
        """Drop all points and the previous sample (the next sample starts afresh)."""
        self._count = 0
        self._head = 0            # index of the next write
        self._prev: tuple[float, float, np.ndarray] | None = None

    def __len__(self) -> int:
        return self._count

    def _is_valid(self, t: float, angle: float, values: np.ndarray) -> bool:
        if not (math.isfinite(t) and math.isfinite(angle)) or values.ndim != 1:
            return False
        if not np.all(np.isfinite(values)):
            return False
        if self._n_values is not None and values.shape[0] != self._n_values:
            return False
        if self._prev is not None:
            t_prev, angle_prev, _ = self._prev
            return t > t_prev and angle >= angle_prev
        return True

    def _store(self, t: float, values: np.ndarray) -> None:
        if self._values is None:
            self._values = np.zeros((self.capacity, values.shape[0]))
        self._times[self._head] = t
        self._values[self._head] = values
        self._head = (self._head + 1) % self.capacity
        self._count = min(self._count + 1, self.capacity)

    def _section_indices(self, angle_a: float, angle_b: float) -> range:
        """Integers m with angle_a < phase + 2 pi m <= angle_b."""
        m_first = math.floor((angle_a - self.phase_rad) / TWO_PI) + 1
        m_last = math.floor((angle_b - self.phase_rad) / TWO_PI)
        return range(m_first, m_last + 1)

    def feed(self, t: float, spindle_angle_rad: float, values) -> int:
        """Add a sample at time ``t`` [s]; return the number of section points stored."""
        try:
            t, angle = float(t), float(spindle_angle_rad)
            values = np.array(values, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            self.rejected_count += 1
            return 0
        if not self._is_valid(t, angle, values):
            self.rejected_count += 1
            return 0
        self._n_values = values.shape[0]
        stored = 0
        if self._prev is not None:
            t_a, angle_a, values_a = self._prev
            for m in self._section_indices(angle_a, angle):
                # angle_b > angle_a here, since a section angle lies in (angle_a, angle_b].
                frac = (self.phase_rad + TWO_PI * m - angle_a) / (angle - angle_a)
                self._store(t_a + frac * (t - t_a), values_a + frac * (values - values_a))
                stored += 1
        self._prev = (t, angle, values)
        return stored

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """``(times [s], values (N, n_values))`` of the stored points, oldest to newest."""
        n_values = self._n_values or 0
        if self._count == 0:
            return np.zeros(0), np.zeros((0, n_values))
        order = (self._head - self._count + np.arange(self._count)) % self.capacity
        return self._times[order].copy(), self._values[order].copy()


@dataclass
class PoincareClass:
    """Classification of a Poincare point set.

    Attributes
    ----------
    regime : str
        ``"period-n"`` (n = 1..max_period), ``"quasi-periodic"``, ``"chaotic"`` or
        ``"insufficient-data"``.
    period : int or None
        n for a period-n regime, else ``None``.
    spread : float
        RMS distance of the points from their class centroid, relative to the amplitude
        scale (dimensionless; classes are ``i mod n`` for period-n, all points otherwise).
    n_clusters : int
        Number of clusters of radius ``rel_tol`` (counted on at most
        :data:`MAX_CLUSTER_POINTS` points, stops at :data:`MAX_CLUSTERS`).
    dimension : float
        Correlation-dimension estimate (NaN if not computed).
    divergence : float
        Median ln growth of nearest-neighbour separation over :data:`DIVERGENCE_STEPS`
        returns (NaN if not computed).
    """

    regime: str
    period: int | None
    spread: float
    n_clusters: int
    dimension: float = math.nan
    divergence: float = math.nan


def amplitude_scales(points: np.ndarray) -> np.ndarray:
    """Per-column amplitude scale: max of range and RMS about zero, floored.

    RMS about zero (the static equilibrium / well centre) keeps a fixed point's scale its
    distance from the origin, so noise on a period-1 point stays small relative to it.
    """
    spread = points.max(axis=0) - points.min(axis=0)
    rms = np.sqrt(np.mean(points ** 2, axis=0))
    scales = np.maximum(spread, rms)
    floor = max(REL_COLUMN_FLOOR * float(scales.max()), ABS_SCALE_FLOOR)
    return np.maximum(scales, floor)


def shape_normalised(points: np.ndarray) -> np.ndarray:
    """Points centred and divided per column by their range (floored): the set's shape."""
    spread = points.max(axis=0) - points.min(axis=0)
    floor = max(REL_COLUMN_FLOOR * float(spread.max()), ABS_SCALE_FLOOR)
    return (points - points.mean(axis=0)) / np.maximum(spread, floor)


def class_deviations(points: np.ndarray, n: int) -> np.ndarray:
    """Distance of each point from the centroid of its class ``i mod n``."""
    deviations = np.empty(len(points))
    for r in range(n):
        members = points[r::n]
        deviations[r::n] = np.linalg.norm(members - members.mean(axis=0), axis=1)
    return deviations


def detect_period(points: np.ndarray, rel_tol: float, max_period: int) -> int | None:
    """Smallest n <= max_period whose classes ``i mod n`` all lie within ``rel_tol``.

    ``points`` are amplitude-normalised.  Needs :data:`MIN_POINTS_PER_CLASS` points per class.
    """
    for n in range(1, max_period + 1):
        if len(points) < MIN_POINTS_PER_CLASS * n:
            break
        if class_deviations(points, n).max() <= rel_tol:
            return n
    return None


def count_clusters(points: np.ndarray, radius: float) -> int:
    """Leader clustering: a point within ``radius`` of a leader joins it, else leads anew."""
    leaders: list[np.ndarray] = []
    for p in points[-MAX_CLUSTER_POINTS:]:
        if leaders and np.min(np.linalg.norm(np.array(leaders) - p, axis=1)) <= radius:
            continue
        leaders.append(p)
        if len(leaders) >= MAX_CLUSTERS:
            break
    return len(leaders)


def correlation_dimension(points: np.ndarray) -> float:
    """Grassberger-Procaccia slope of ln C(r) vs ln r over :data:`CORRELATION_FRACTION_RANGE`.

    ``points`` should be shape-normalised; ~1 for a closed curve, ~2 for a filled area.
    """
    distances = np.sort(pdist(points))
    distances = distances[distances > 0.0]
    if len(distances) < 2:
        return math.nan
    lo, hi = (distances[int(f * (len(distances) - 1))] for f in CORRELATION_FRACTION_RANGE)
    if not hi > lo > 0.0:
        return math.nan
    radii = np.geomspace(lo, hi, CORRELATION_RADII)
    fractions = np.searchsorted(distances, radii, side="right") / len(distances)
    return float(np.polyfit(np.log(radii), np.log(fractions), 1)[0])


def neighbour_divergence(points: np.ndarray, steps: int = DIVERGENCE_STEPS) -> float:
    """Median ln(|x_{i+s} - x_{j+s}| / |x_i - x_j|) over nearest-neighbour pairs (i, j).

    A data-driven stretching over ``steps`` section returns: ~0 on an invariant circle
    (the return map is conjugate to a rotation), ~``steps`` times the per-return Lyapunov
    exponent on a chaotic set.  ``points`` must be consecutive returns.
    """
    base = points[:-steps]
    if len(base) < 2:
        return math.nan
    d0, idx = cKDTree(base).query(base, k=2)
    i = np.arange(len(base))
    j = idx[:, 1]
    separated = d0[:, 1] > 0.0
    later = np.linalg.norm(points[i[separated] + steps] - points[j[separated] + steps], axis=1)
    # Identical later points (exact period) give ln 0: clamp to the smallest normal float.
    growth = np.log(np.maximum(later, np.finfo(float).tiny) / d0[separated, 1])
    return float(np.median(growth)) if len(growth) else math.nan


def classify_poincare(points, max_lyapunov: float | None = None,
                      rel_tol: float = DEFAULT_REL_TOL,
                      max_period: int = DEFAULT_MAX_PERIOD,
                      min_points: int = DEFAULT_MIN_POINTS,
                      lyapunov_zero_tol: float = DEFAULT_LYAPUNOV_ZERO_TOL) -> PoincareClass:
    """Classify consecutive Poincare points ``(N, d)`` (e.g. ``PoincareBuffer.points()[1]``).

    1. Columns are divided by their amplitude scale (:func:`amplitude_scales`).
    2. Period-n (n <= ``max_period``, smallest first): every point lies within ``rel_tol``
       of the centroid of its class ``i mod n``.  A periodic set is periodic whatever
       ``max_lyapunov`` says (the exponent may not have converged; the points are direct).
    3. Otherwise: a clearly positive ``max_lyapunov`` [1/s] means chaotic, a clearly
       negative one excludes chaos (quasi-periodic); near zero or absent, the geometry of the
       most recent :data:`MAX_GEOMETRY_POINTS` points decides: chaotic if the correlation
       dimension is area-like (>= :data:`AREA_DIMENSION_THRESHOLD`) or nearest neighbours
       separate (:func:`neighbour_divergence` >= :data:`DIVERGENCE_THRESHOLD`), else
       quasi-periodic (a closed curve).  Transients should be discarded beforehand.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 1:
        pts = pts[:, None]
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < min_points:
        return PoincareClass(regimes.INSUFFICIENT_DATA, None, math.nan, 0)
    normalised = pts / amplitude_scales(pts)
    n_clusters = count_clusters(normalised, rel_tol)
    period = detect_period(normalised, rel_tol, max_period)
    spread = float(np.sqrt(np.mean(class_deviations(normalised, period or 1) ** 2)))
    if period is not None:
        return PoincareClass(regimes.period_regime(period), period, spread, n_clusters)
    verdict = regimes.exponent_regime(max_lyapunov, lyapunov_zero_tol)
    if len(pts) < MIN_GEOMETRY_POINTS:
        return PoincareClass(verdict or regimes.INSUFFICIENT_DATA, None, spread, n_clusters)
    shape = shape_normalised(pts[-MAX_GEOMETRY_POINTS:])
    dimension = correlation_dimension(shape)
    divergence = neighbour_divergence(shape)
    if verdict is None:
        irregular = dimension >= AREA_DIMENSION_THRESHOLD or divergence >= DIVERGENCE_THRESHOLD
        verdict = regimes.CHAOTIC if irregular else regimes.QUASI_PERIODIC
    return PoincareClass(verdict, None, spread, n_clusters, dimension, divergence)
