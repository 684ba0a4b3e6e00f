"""The field preset (drillstring_sim.model.presets.field_string): its torsional FE modes.

Two sections of one steel, the pipe fixed at the top (kinematic top drive), the collars free at
the bit: the closed form J_1 / J_2 = tan(k L_1) tan(k L_2) (shaft_modes.two_section_frequencies).
The FE string (60 + 10 linear elements, consistent mass) lies within 0.1 % above it for the
first three modes (measured 0.0002 %, 0.012 %, 0.046 %).
"""
import math

import numpy as np
import pytest

from drillstring_sim.model.presets import field_string
from drillstring_sim.torsion.shaft_modes import two_section_frequencies
from drillstring_sim.torsion.system import from_config, rpm_to_rad_s

CFG = field_string()


def _closed_form(n_modes=3):
    polar = [math.pi / 32.0 * (d_o ** 4 - d_i ** 4) for d_o, d_i in (
        (CFG.drillpipe_outer_diameter, CFG.drillpipe_inner_diameter),
        (CFG.collar_outer_diameter, CFG.collar_inner_diameter))]
    return two_section_frequencies(math.sqrt(CFG.shear_modulus / CFG.density),
                                   (CFG.drillpipe_length, CFG.collar_length), polar, n_modes)


def _fe_frequencies(system):
    ev = np.linalg.eigvals(system.A)
    return np.sort(np.abs(ev.imag[ev.imag > 0]))


def test_preset_is_a_validated_config_with_three_torsional_modes():
    assert CFG.torsional_modes == 3 and CFG.drillpipe_length == 2000.0 and CFG.collar_length == 150.0
    assert field_string(wob_n=1e5).wob_n == 1e5
    with pytest.raises(ValueError, match="^wob_n:"):
        field_string(wob_n=-1.0)


def test_fe_torsional_modes_match_the_two_section_closed_form():
    undamped = from_config(CFG.replace(torsional_damping_ratio=0.0), 60.0)
    fe = _fe_frequencies(undamped)
    exact = _closed_form()
    assert exact[0] == pytest.approx(1.129, abs=1e-3)  # rad/s: a stick-slip period of several s
    np.testing.assert_allclose(fe, exact, rtol=1e-3)
    assert np.all(fe >= exact * (1 - 1e-12))  # consistent mass: an upper bound


def test_steady_state_turns_the_bit_at_the_set_speed():
    system = from_config(CFG, 60.0)
    x = system.steady_state(rpm_to_rad_s(60.0))
    assert system.bit_speed(x) == pytest.approx(2 * math.pi, rel=1e-12)
    for top in ("kinematic", "inertia"):
        s = from_config(CFG.replace(top_drive=top), 60.0)
        x = s.steady_state(rpm_to_rad_s(60.0))
        friction = s.bit.slip_torque(rpm_to_rad_s(60.0))
        np.testing.assert_allclose(s.A @ x + s.c + s.g * friction, 0.0, atol=1e-9)
        assert s.bit_speed(x) == pytest.approx(2 * math.pi, rel=1e-9)


def test_stiff_pi_top_drive_approaches_the_kinematic_top():
    """A top drive whose PI loop is far stiffer than the string holds the set speed: the Hopf
    point in WOB tends to the kinematic top's (measured 0.06 % apart at k_p = k_i = 1e7), while
    the default loop (k_p = 2e4 N m s/rad, k_i = 1e4 N m/rad, J_td = 930 kg m^2) moves it to
    176.6 kN (+52 %): a compliant top drive absorbs part of the torsional energy."""
    omega = rpm_to_rad_s(60.0)
    kinematic = from_config(CFG, 60.0).hopf_wob(omega, 1e3, 1e6)
    stiff = from_config(CFG.replace(top_drive="inertia", top_drive_kp=1e7, top_drive_ki=1e7), 60.0)
    assert stiff.hopf_wob(omega, 1e3, 1e6) == pytest.approx(kinematic, rel=1e-3)
    soft = from_config(CFG.replace(top_drive="inertia"), 60.0).hopf_wob(omega, 1e3, 1e7)
    assert soft / kinematic == pytest.approx(1.52, abs=0.01)
