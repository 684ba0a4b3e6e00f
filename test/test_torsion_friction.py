"""Bit friction law of Navarro-Lopez & Cortes (2007) with the Karnopp stick band."""
import math

import pytest

from drillstring_sim.torsion.bit_friction import BitFriction

LAW = BitFriction()  # NL&C 2007: wob 97,347 N, R_b 0.155575 m, mu_cb 0.5, mu_sb 0.8, gamma_b 0.9


def test_friction_coefficient_closed_form():
    # mu_b(2 rad/s) = 0.5 + 0.3 exp(-1.8), by hand
    assert LAW.mu(2.0) == pytest.approx(0.5 + 0.3 * math.exp(-1.8), rel=1e-15)
    assert LAW.mu(-2.0) == LAW.mu(2.0)
    assert LAW.mu(0.0) == pytest.approx(0.8)
    assert LAW.mu(1e3) == pytest.approx(0.5)


def test_slip_torque_is_odd_and_static_limit_is_wob_r_mu_sb():
    ts = 97_347.0 * 0.155575 * 0.8
    assert LAW.static_limit_nm == pytest.approx(ts)
    assert LAW.slip_torque(3.0) == pytest.approx(-LAW.slip_torque(-3.0))
    assert LAW.slip_torque(0.0, direction=-1.0) == pytest.approx(-ts)


def test_slip_torque_slope_matches_central_difference():
    w, h = 1.7, 1e-6
    fd = (LAW.slip_torque(w + h) - LAW.slip_torque(w - h)) / (2 * h)
    assert LAW.slip_torque_slope(w) == pytest.approx(fd, rel=1e-7)
    assert LAW.slip_torque_slope(w) < 0.0  # velocity weakening


def test_karnopp_stuck_bit_balances_net_torque_up_to_static_limit():
    ts = LAW.static_limit_nm
    assert LAW.karnopp_torque(0.0, 0.6 * ts) == 0.6 * ts
    assert LAW.karnopp_torque(0.5e-6, -0.9 * ts) == -0.9 * ts
    assert LAW.karnopp_torque(0.0, 1.2 * ts) == ts
    assert LAW.karnopp_torque(0.0, -1.2 * ts) == -ts
    # outside the band: the slip law, whatever the net torque
    assert LAW.karnopp_torque(2e-6, 0.1 * ts) == pytest.approx(LAW.slip_torque(2e-6))


def test_regularised_law_approaches_slip_law_away_from_zero():
    reg = 1e-3
    for w in (0.05, 1.0, -4.0):
        assert LAW.regularised_torque(w, reg) == pytest.approx(LAW.slip_torque(w), rel=1e-12)
    assert LAW.regularised_torque(0.0, reg) == 0.0
    w, h = 2e-4, 1e-9
    fd = (LAW.regularised_torque(w + h, reg) - LAW.regularised_torque(w - h, reg)) / (2 * h)
    assert LAW.regularised_slope(w, reg) == pytest.approx(fd, rel=1e-6)


@pytest.mark.parametrize("field, value, words", [
    ("wob_n", -1.0, "wob_n: must be >= 0 N"),
    ("stick_band_rad_s", 0.0, "stick_band_rad_s: must be > 0"),
    ("stick_band_rad_s", -1e-6, "stick_band_rad_s: must be > 0"),
    ("mu_sb", 0.4, "mu_sb: must be >= mu_cb"),
    ("bit_radius_m", 0.0, "bit_radius_m: must be > 0 m"),
    ("v_f_rad_s", 0.0, "v_f_rad_s: must be > 0"),
    ("gamma_b", -0.1, "gamma_b: must be >= 0"),
    ("wob_n", float("nan"), "wob_n: expected a finite number"),
    ("mu_cb", "0.5", "mu_cb: expected a finite number"),
])
def test_bad_parameters_are_rejected_by_name(field, value, words):
    with pytest.raises(ValueError, match=words):
        BitFriction(**{field: value})
