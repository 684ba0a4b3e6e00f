"""FE torsional modes of a uniform shaft against the closed form (issue 20, verification 1).

A 1000 m steel drill pipe (OD 127 mm, ID 108.6 mm, G = 80 GPa, rho = 7850 kg/m^3;
J_shaft = rho J_p L = 93.3 kg m^2) with a bottom-hole inertia of 100 kg m^2, the top fixed or
carrying a 500 kg m^2 top-drive inertia.  Linear elements with consistent mass overestimate
omega by about (beta h)^2 / 24, so the third mode (beta L about 6.4) needs more than 40
elements for 0.1 %: 60 give 0.05 %, and doubling the mesh quarters the error.
"""
import numpy as np
import pytest

from drillstring_sim.model.elements import TimoshenkoBeamElement
from drillstring_sim.torsion.shaft_modes import closed_form_torsional_frequencies, fe_torsional_frequencies

LENGTH_M = 1000.0
BIT_INERTIA = 100.0
TOP_INERTIA = 500.0


def _element(n_elements):
    return TimoshenkoBeamElement(length=LENGTH_M / n_elements, outer_diameter=0.127, inner_diameter=0.1086,
                                 youngs_modulus=210e9, shear_modulus=80e9, density=7850.0,
                                 shear_coefficient=0.0)


@pytest.mark.parametrize("top", [None, TOP_INERTIA], ids=["top fixed", "top inertia"])
def test_first_three_modes_within_0p1_percent(top):
    n = 60
    fe = fe_torsional_frequencies(_element(n), n, BIT_INERTIA, top)[:3]
    exact = closed_form_torsional_frequencies(_element(n), LENGTH_M, BIT_INERTIA, top)
    assert len(exact) == 3
    np.testing.assert_allclose(fe, exact, rtol=1e-3)
    assert np.all(fe >= exact)  # consistent mass: an upper bound (Rayleigh-Ritz)


@pytest.mark.parametrize("top", [None, TOP_INERTIA], ids=["top fixed", "top inertia"])
def test_error_falls_as_h_squared(top):
    exact = closed_form_torsional_frequencies(_element(40), LENGTH_M, BIT_INERTIA, top)
    err = [fe_torsional_frequencies(_element(n), n, BIT_INERTIA, top)[:3] / exact - 1.0 for n in (40, 80)]
    np.testing.assert_allclose(err[0] / err[1], 4.0, rtol=0.05)


def test_heavy_bit_limit_is_the_lumped_pendulum():
    """With J_b >> J_shaft the first mode is sqrt(k / (J_b + J_shaft / 3)), k = G J_p / L."""
    n, heavy = 40, 1e5
    el = _element(n)
    k = el.shear_modulus * el.polar_moment / LENGTH_M
    j_shaft = el.density * el.polar_moment * LENGTH_M
    first = closed_form_torsional_frequencies(el, LENGTH_M, heavy)[0]
    assert first == pytest.approx(np.sqrt(k / (heavy + j_shaft / 3.0)), rel=1e-6)
    assert fe_torsional_frequencies(el, n, heavy)[0] == pytest.approx(first, rel=1e-6)
