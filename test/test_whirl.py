"""Whirl direction, frequency, share and contact (drillstring_analysis.drillstring.whirl).

Closed forms: circular orbits e^{+-i 2 pi f t} are forward / backward at +-f with all the power
on one side; an ellipse x = a cos, y = b sin splits its power (a+b)^2 : (a-b)^2 between the two
sides -- exact when the window holds whole cycles (the Hann taper then leaks into the two
neighbouring bins only).  The thesis model (default configuration): at 45 rpm the synchronous
forward whirl rolls on both stabilizers (contact flags set throughout), at 55 rpm (chaotic) the
whirl is still forward but the stabilizers leave the wall about 30 % of the time.
"""
import numpy as np
import pytest

from drillstring_analysis.drillstring.whirl import (BACKWARD, BACKWARD_WHIRL, FORWARD, FORWARD_WHIRL, MIXED, NONE,
                                                   WhirlSettings, whirl)
from drillstring_sim.integration import stepper

import orbits

DT = 0.01
T = np.arange(4000) * DT      # 40 s


def ellipse(a, b, f_hz, t=T):
    return a * np.cos(2 * np.pi * f_hz * t), b * np.sin(2 * np.pi * f_hz * t)


@pytest.mark.parametrize("sign, direction, regime", [(1.0, FORWARD, FORWARD_WHIRL), (-1.0, BACKWARD, BACKWARD_WHIRL)])
def test_circular_orbits_whirl_forward_and_backward(sign, direction, regime):
    f = 1.25                                     # 50 whole cycles in the window
    est = whirl(*ellipse(0.02, sign * 0.02, f), DT)
    assert est.ready and est.direction == direction and est.regime == regime
    assert est.frequency_hz == pytest.approx(sign * f, rel=1e-12)
    assert est.share == pytest.approx(1.0, abs=1e-12)


def test_off_bin_frequency_is_refined_between_bins():
    f = 1.2345                                   # 49.38 cycles: between bins 0.025 Hz apart
    est = whirl(*ellipse(0.02, -0.02, f), DT)
    assert est.direction == BACKWARD
    assert est.frequency_hz == pytest.approx(-f, abs=0.002)      # a tenth of a bin
    assert est.share > 0.9999


@pytest.mark.parametrize("a, b, direction", [(1.0, 0.6, FORWARD), (1.0, -0.6, BACKWARD), (1.0, 0.1, MIXED)])
def test_elliptic_orbit_splits_its_power_between_the_two_directions(a, b, direction):
    est = whirl(*ellipse(a, b, 0.5), DT)
    assert est.share == pytest.approx((abs(a) + abs(b)) ** 2 / (2.0 * (a * a + b * b)), rel=1e-12)
    assert est.direction == direction
    assert (est.regime is None) == (direction == MIXED)


def test_contact_from_flags_or_from_the_radius_against_the_clearance():
    x, y = ellipse(0.0254, 0.0254, 1.25)
    rolling = whirl(x, y, DT, clearance_m=0.0253)
    assert rolling.contact_fraction == 1.0 and rolling.sustained_contact
    assert whirl(x, y, DT, clearance_m=0.03).contact_fraction == 0.0
    bouncing = whirl(x, y, DT, contact=x > 0.0)                 # on the wall half of each cycle
    assert bouncing.contact_fraction == pytest.approx(0.5, abs=2e-3) and not bouncing.sustained_contact
    assert whirl(x, y, DT).contact_fraction is None


def test_no_motion_short_window_and_bad_input():
    still = whirl(np.full(100, 0.01), np.zeros(100), DT)
    assert still.ready and still.direction == NONE and still.share == 0.0
    short = whirl(np.zeros(10), np.zeros(10), DT)
    assert not short.ready and short.reason == "too short: 10 samples, need 64"
    with pytest.raises(ValueError, match="x, y: must be finite"):
        whirl(np.r_[np.zeros(99), np.nan], np.zeros(100), DT)
    with pytest.raises(ValueError, match="contact"):
        whirl(np.zeros(100), np.zeros(100), DT, contact=np.zeros(5))
    with pytest.raises(ValueError, match="min_share"):
        WhirlSettings(min_share=0.0)


STABILIZERS = ("upper_stabilizer", "lower_stabilizer")     # the columns of contact_flags


def _thesis_whirl(rpm, start, duration_s):
    """The whirl of each stabilizer over ``duration_s`` [s] from ``start``."""
    run = stepper.simulate(orbits.default_system(), rpm, duration_s=duration_s, state=start, sample_rate_hz=1 / DT)
    motion = [run.points[f"{point}_displacement"] for point in STABILIZERS]
    return [whirl(m[:, 0], m[:, 1], DT, contact=run.contact_flags[:, column]) for column, m in enumerate(motion)]


@pytest.mark.slow          # 1 s settling 300 revolutions at 45 rpm, used by no quick test
@pytest.mark.chaotic
def test_thesis_model_at_45_rpm_whirls_forward_synchronously_on_the_wall():
    """Three starts 1e-9 apart on the settled 45 rpm motion: a synchronous forward whirl
    (0.75 Hz = 45 rpm / 60; the refined peak measured 0.74996 Hz, bins 1/30 Hz apart), one-sided (share > 0.99), with both
    stabilizers in contact at every sample."""
    for start in orbits.perturbed_starts(orbits.settled(45.0)):
        for est in _thesis_whirl(45.0, start, 30.0):
            assert est.direction == FORWARD
            assert est.frequency_hz == pytest.approx(0.75, abs=2e-3)
            assert est.share > 0.99
            assert est.contact_fraction == 1.0 and est.sustained_contact


@pytest.mark.slow
@pytest.mark.chaotic
def test_thesis_model_at_55_rpm_whirls_forward_with_intermittent_contact():
    """Three starts on the 55 rpm attractor (37 s apart): the dominant frequency is still the
    spin's (55 / 60 Hz; measured 0.91668-0.91688), forward, share about 0.95; each stabilizer is on the wall about 70 % of
    the time -- bouncing, not sustained."""
    for start in orbits.attractor_starts(55.0):
        for est in _thesis_whirl(55.0, start, 60.0):
            assert est.direction == FORWARD
            assert est.frequency_hz == pytest.approx(55.0 / 60.0, abs=2e-3)
            assert est.share > 0.85
            assert 0.5 < est.contact_fraction < 0.9 and not est.sustained_contact
