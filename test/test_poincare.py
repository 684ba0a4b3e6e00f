"""Tests of drillstring_analysis.chaos.poincare: section buffer and point-set classification."""
from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring_analysis.chaos.poincare import (PoincareBuffer, classify_poincare, correlation_dimension,
                                                 neighbour_divergence, shape_normalised)

GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0        # most irrational rotation number
#: Henon map (a = 1.4, b = 0.3): largest Lyapunov exponent per iterate and correlation
#: dimension (Grassberger & Procaccia 1983).
HENON_LYAPUNOV, HENON_D2 = 0.419, 1.21


def henon_points(n, a=1.4, b=0.3, discard=100):
    x, y, out = 0.1, 0.1, []
    for i in range(n + discard):
        x, y = 1.0 - a * x * x + y, b * x
        if i >= discard:
            out.append((x, y))
    return np.array(out)


def rotation_on_ellipse(n, rotation=GOLDEN, semi_axes=(1.0, 0.3), centre=(0.5, 0.2)):
    theta = 2.0 * math.pi * rotation * np.arange(n)
    return np.column_stack([centre[0] + semi_axes[0] * np.cos(theta),
                            centre[1] + semi_axes[1] * np.sin(theta)])


def ueda_duffing_section(n, settle=200, steps_per_period=100):
    """Stroboscopic points of x'' + 0.05 x' + x^3 = 7.5 cos t (Ueda's chaotic attractor)."""
    def rhs(t, x, v):
        return v, -0.05 * v - x ** 3 + 7.5 * math.cos(t)
    x, v, t = 3.0, 4.0, 0.0
    h = 2.0 * math.pi / steps_per_period
    out = []
    for m in range(n + settle):
        for _ in range(steps_per_period):
            k1 = rhs(t, x, v)
            k2 = rhs(t + h / 2, x + h / 2 * k1[0], v + h / 2 * k1[1])
            k3 = rhs(t + h / 2, x + h / 2 * k2[0], v + h / 2 * k2[1])
            k4 = rhs(t + h, x + h * k3[0], v + h * k3[1])
            x += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            v += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            t += h
        if m >= settle:
            out.append((x, v))
    return np.array(out)


def periodic_points(period, n=400, rel_noise=1e-4, seed=0):
    """Period-n section of (x, y, vx, vy) ~ 1 cm, 1 cm/s with relative noise."""
    rng = np.random.default_rng(seed)
    orbit = 0.02 + 0.01 * rng.standard_normal((period, 4))
    pts = orbit[np.arange(n) % period]
    return pts * (1.0 + rel_noise * rng.standard_normal(pts.shape))


# --- classification -----------------------------------------------------------------

@pytest.mark.parametrize("period", [1, 2, 5, 8])
def test_periodic_sets_are_period_n(period):
    c = classify_poincare(periodic_points(period))
    assert c.regime == f"period-{period}" and c.period == period
    assert c.n_clusters == period
    assert c.spread < 1e-3


def test_period_one_with_numerical_noise_is_one_cluster():
    c = classify_poincare(periodic_points(1, rel_noise=1e-3))
    assert (c.regime, c.n_clusters) == ("period-1", 1)


def test_period_two_is_not_reported_as_period_four():
    assert classify_poincare(periodic_points(2)).period == 2
    # ... and a period-4 set is not mistaken for period 2.
    assert classify_poincare(periodic_points(4)).period == 4


def test_noise_above_tolerance_is_not_periodic():
    c = classify_poincare(periodic_points(1, rel_noise=0.05, n=400))
    assert c.period is None


def test_irrational_rotation_on_ellipse_is_quasi_periodic():
    c = classify_poincare(rotation_on_ellipse(2000))
    assert c.regime == "quasi-periodic" and c.period is None
    assert c.dimension == pytest.approx(1.0, abs=0.1)
    assert abs(c.divergence) < 0.1


def test_rotation_near_rational_is_quasi_periodic_not_period_5():
    # 5 * rotation misses an integer by 5e-3 turns: close returns after 5, but not periodic.
    c = classify_poincare(rotation_on_ellipse(2000, rotation=0.2 + 1e-3))
    assert c.regime == "quasi-periodic"


def test_henon_attractor_is_chaotic():
    pts = henon_points(2000)
    c = classify_poincare(pts)
    assert c.regime == "chaotic" and c.period is None
    assert c.dimension == pytest.approx(HENON_D2, abs=0.05)
    # Neighbours separate like exp(lambda * 8 iterates), within finite-sample scatter.
    assert c.divergence == pytest.approx(8 * HENON_LYAPUNOV, rel=0.3)


def test_forced_duffing_section_is_chaotic():
    c = classify_poincare(ueda_duffing_section(1200))
    assert c.regime == "chaotic"
    assert c.dimension > 1.4


def test_correlation_dimension_of_known_sets():
    rng = np.random.default_rng(3)
    square = rng.random((1500, 2))
    circle = rotation_on_ellipse(1500, semi_axes=(1.0, 1.0))
    # Edge effects pull a finite square slightly below 2.
    assert correlation_dimension(shape_normalised(square)) == pytest.approx(2.0, abs=0.15)
    assert correlation_dimension(shape_normalised(circle)) == pytest.approx(1.0, abs=0.05)


def test_neighbour_divergence_of_a_rotation_is_zero():
    circle = rotation_on_ellipse(1000, semi_axes=(1.0, 1.0))
    # Rigid rotation: distances are preserved exactly.
    assert neighbour_divergence(circle) == pytest.approx(0.0, abs=1e-9)


def test_lyapunov_exponent_tips_the_non_periodic_verdict():
    curve, henon = rotation_on_ellipse(2000), henon_points(2000)
    assert classify_poincare(curve, max_lyapunov=0.05).regime == "chaotic"
    assert classify_poincare(henon, max_lyapunov=-0.05).regime == "quasi-periodic"
    # Inside the zero band the geometry decides.
    assert classify_poincare(henon, max_lyapunov=1e-4).regime == "chaotic"
    # A periodic set stays periodic: the points are direct evidence.
    assert classify_poincare(periodic_points(3), max_lyapunov=0.05).regime == "period-3"


def test_too_few_points_is_insufficient_data():
    assert classify_poincare(periodic_points(1, n=10)).regime == "insufficient-data"
    assert classify_poincare(np.full((100, 2), np.nan)).regime == "insufficient-data"
    # Enough to see a period but not to judge geometry.
    assert classify_poincare(henon_points(60)).regime == "insufficient-data"
    assert classify_poincare(henon_points(60), max_lyapunov=0.5).regime == "chaotic"


# --- buffer -------------------------------------------------------------------------

def test_buffer_interpolates_a_sinusoid_within_linear_error_bound():
    omega, phi, phase = 2.0 * math.pi * 0.75, 0.4, 1.0    # rad/s, rad, rad
    rng = np.random.default_rng(7)
    dt = rng.uniform(0.005, 0.03, size=20000)               # s, irregular sampling
    t = np.cumsum(dt)
    buf = PoincareBuffer(capacity=1000, phase_rad=phase)
    for ti in t:
        # Spindle synchronous with the whirl: angle = omega t.
        buf.feed(ti, omega * ti, [math.cos(omega * ti + phi), -omega * math.sin(omega * ti + phi)])
    times, values = buf.points()
    n_expected = math.floor((omega * t[-1] - phase) / (2 * math.pi)) - \
        math.floor((omega * t[0] - phase) / (2 * math.pi))
    assert len(buf) == len(times) == n_expected
    # Linear interpolation error <= h^2 max|x''| / 8 with h the largest sample spacing.
    bound = dt.max() ** 2 * omega ** 2 / 8.0
    assert np.max(np.abs(values[:, 0] - math.cos(phase + phi))) <= bound
    assert np.max(np.abs(values[:, 1] + omega * math.sin(phase + phi))) <= bound * omega
    assert np.max(np.abs(values[:, 0] - math.cos(phase + phi))) > 0.0   # really interpolated
    # Angle is linear in time, so crossing times are exact: omega t_m = phase + 2 pi m.
    m = np.round((omega * times - phase) / (2 * math.pi))
    np.testing.assert_allclose(times, (phase + 2 * math.pi * m) / omega, rtol=1e-12)
    assert np.all(np.diff(m) == 1)


def test_buffer_stores_every_crossing_of_a_long_step():
    buf = PoincareBuffer(capacity=10)
    buf.feed(0.0, 0.5, [0.0])
    # 0.5 -> 0.5 + 3.5 turns passes 2 pi, 4 pi, 6 pi.
    assert buf.feed(1.0, 0.5 + 7.0 * math.pi, [1.0]) == 3
    times, values = buf.points()
    expected_frac = (2 * math.pi * np.arange(1, 4) - 0.5) / (7.0 * math.pi)
    np.testing.assert_allclose(times, expected_frac)
    np.testing.assert_allclose(values[:, 0], expected_frac)


def test_buffer_sample_exactly_on_the_section_counts_once():
    buf = PoincareBuffer(capacity=10, phase_rad=0.0)
    assert buf.feed(0.0, 2 * math.pi - 0.1, [1.0]) == 0
    assert buf.feed(1.0, 2 * math.pi, [2.0]) == 1
    assert buf.feed(2.0, 2 * math.pi + 0.1, [3.0]) == 0
    np.testing.assert_allclose(buf.points()[1][:, 0], [2.0])


def test_buffer_ring_drops_oldest():
    buf = PoincareBuffer(capacity=5)
    for k in range(13):
        buf.feed(float(k), 2 * math.pi * k + 0.5, [float(k), -float(k)])
    times, values = buf.points()
    assert len(buf) == 5
    # Crossing 2 pi m lies between samples m - 1 and m, at fraction (2 pi - 0.5) / (2 pi);
    # 12 crossings in all, the last 5 (m = 8..12) kept.
    frac = (2 * math.pi - 0.5) / (2 * math.pi)
    np.testing.assert_allclose(values[:, 0], np.arange(8, 13) - 1 + frac)
    np.testing.assert_allclose(times, np.arange(8, 13) - 1 + frac)
    buf.clear()
    assert len(buf) == 0 and buf.points()[1].shape == (0, 2)


def test_buffer_counts_and_skips_bad_samples():
    buf = PoincareBuffer(capacity=10)
    assert buf.feed(0.0, 0.0, [1.0, 2.0]) == 0
    bad = [(0.0, 1.0, [1.0, 2.0]),           # time not increasing
           (1.0, -0.1, [1.0, 2.0]),          # angle decreasing
           (1.0, 1.0, [np.nan, 2.0]),        # non-finite value
           (np.nan, 1.0, [1.0, 2.0]),        # non-finite time
           (1.0, np.inf, [1.0, 2.0]),        # non-finite angle
           (1.0, 1.0, [1.0, 2.0, 3.0]),      # wrong length
           ("t", 1.0, [1.0, 2.0])]           # not a number
    for sample in bad:
        assert buf.feed(*sample) == 0
    assert buf.rejected_count == len(bad)
    # The good history is intact: the next good sample crosses 2 pi from angle 0.
    assert buf.feed(1.0, 4.0 * math.pi, [3.0, 4.0]) == 2
    np.testing.assert_allclose(buf.points()[1], [[2.0, 3.0], [3.0, 4.0]])
