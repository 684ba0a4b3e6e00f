"""Element-level checks of the Timoshenko beam element against textbook closed forms.

Every matrix of :class:`TimoshenkoBeamElement` is compared entry by entry with the
closed-form matrices of Przemieniecki (Theory of Matrix Structural Analysis, 1968) and the
classical consistent matrices of the cubic Hermite (shear-free) element, and the static
cantilever deflection is compared with the Timoshenko beam solution.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring_sim.model.config import ModelConfig
from drillstring_sim.model.elements import (AXIAL_DOFS, PLANE_X2_DOFS, PLANE_X3_DOFS, TORSION_DOFS,
                                            TimoshenkoBeamElement, cowper_shear_coefficient)

CFG = ModelConfig()
#: Cowper's k_s of the thesis collar, written out: nu = 0.3, m = ID/OD = 0.0762/0.2286 = 1/3.
_M2 = (1.0 / 3.0) ** 2
COLLAR_KS = 6 * 1.3 * (1 + _M2) ** 2 / (8.8 * (1 + _M2) ** 2 + 23.6 * _M2)   # 0.714024...


def make_element(length=2.3, shear_coefficient=COLLAR_KS, tension_start=0.0, tension_end=0.0,
                 rotary_inertia=True):
    return TimoshenkoBeamElement(
        length=length, outer_diameter=CFG.collar_outer_diameter,
        inner_diameter=CFG.collar_inner_diameter, youngs_modulus=CFG.youngs_modulus,
        shear_modulus=CFG.shear_modulus, density=CFG.density,
        shear_coefficient=shear_coefficient, tension_start=tension_start, tension_end=tension_end,
        rotary_inertia=rotary_inertia)


def plane_block(matrix, dofs=PLANE_X2_DOFS):
    return matrix[np.ix_(dofs, dofs)]


def assert_matrix_close(actual, expected, rtol=1e-12):
    """Entry-wise agreement relative to the largest entry of the expected matrix."""
    scale = np.abs(expected).max()
    np.testing.assert_allclose(actual, expected, rtol=0.0, atol=rtol * scale)


# --- section properties -------------------------------------------------------------------
def test_section_properties_closed_form():
    e = make_element()
    d_o, d_i = CFG.collar_outer_diameter, CFG.collar_inner_diameter
    assert e.area == pytest.approx(math.pi / 4 * (d_o ** 2 - d_i ** 2), rel=1e-14)
    assert e.area == pytest.approx(0.036481, rel=1e-4)            # m^2, 8.5 x 1.28 inch collar
    assert e.second_moment == pytest.approx(math.pi / 64 * (d_o ** 4 - d_i ** 4), rel=1e-14)
    assert e.polar_moment == pytest.approx(2 * e.second_moment, rel=1e-14)
    assert e.mass == pytest.approx(CFG.density * e.area * 2.3, rel=1e-14)
    phi = 12 * CFG.youngs_modulus * e.second_moment / (COLLAR_KS * CFG.shear_modulus * e.area * 2.3 ** 2)
    assert e.shear_parameter == pytest.approx(phi, rel=1e-12)
    assert make_element(shear_coefficient=0.0).shear_parameter == 0.0


# --- Cowper's shear coefficient -----------------------------------------------------------
def test_cowper_coefficient_of_the_collar():
    ks = cowper_shear_coefficient(CFG.collar_outer_diameter, CFG.collar_inner_diameter, 0.3)
    # Cowper (1966), hollow circle with m = 1/3: 0.71402 (Table 4.1 pins it, see test_modal.py).
    assert ks == pytest.approx(COLLAR_KS, abs=1e-12)
    assert ks == pytest.approx(0.71402, abs=1e-4)


@pytest.mark.parametrize("nu", [0.0, 0.25, 0.3, 0.49])
def test_cowper_solid_circle(nu):
    assert cowper_shear_coefficient(1.0, 0.0, nu) == pytest.approx(6 * (1 + nu) / (7 + 6 * nu), rel=1e-14)


def test_cowper_solid_circle_value_for_steel():
    assert cowper_shear_coefficient(0.2286, 0.0, 0.3) == pytest.approx(0.8864, abs=1e-4)


@pytest.mark.parametrize("nu", [0.0, 0.3])
def test_cowper_thin_walled_tube_limit(nu):
    limit = 2 * (1 + nu) / (4 + 3 * nu)
    # approaches the thin-walled limit from above as ID/OD -> 1, with O((1 - m)^2) error
    ratios = [0.9, 0.99, 0.999, 0.999999]
    errors = [cowper_shear_coefficient(1.0, m, nu) - limit for m in ratios]
    assert abs(errors[-1]) < 1e-9
    assert all(a > b >= 0 for a, b in zip(errors, errors[1:]))
    if nu == 0.0:
        assert cowper_shear_coefficient(1.0, 0.999999, nu) == pytest.approx(0.5, abs=1e-9)
    else:
        # 2(1+nu)/(4+3nu) is 0.5 only for nu = 0; for steel it is 2.6/4.9 = 0.5306
        assert cowper_shear_coefficient(1.0, 0.999999, nu) == pytest.approx(0.530612, abs=1e-6)


# --- stiffness ----------------------------------------------------------------------------
def przemieniecki_bending(ei, phi, l):
    return ei / ((1 + phi) * l ** 3) * np.array([
        [12, 6 * l, -12, 6 * l],
        [6 * l, (4 + phi) * l ** 2, -6 * l, (2 - phi) * l ** 2],
        [-12, -6 * l, 12, -6 * l],
        [6 * l, (2 - phi) * l ** 2, -6 * l, (4 + phi) * l ** 2]])


@pytest.mark.parametrize("length", [0.5, 2.3, 5.75])
@pytest.mark.parametrize("ks", [COLLAR_KS, 0.0])
def test_bending_plus_shear_stiffness_is_przemieniecki(length, ks):
    e = make_element(length=length, shear_coefficient=ks)
    phi = e.shear_parameter
    if ks:
        assert phi > 1e-3          # the test must actually exercise shear deformation
    expected = przemieniecki_bending(CFG.youngs_modulus * e.second_moment, phi, length)
    assert_matrix_close(plane_block(e.bending_stiffness() + e.shear_stiffness()), expected)
    # with zero tension the full stiffness has the same plane block
    assert_matrix_close(plane_block(e.stiffness_matrix()), expected)


def test_axial_and_torsional_stiffness_and_mass_blocks():
    l = 2.3
    e = make_element(length=l)
    k = e.stiffness_matrix()
    m = e.mass_matrix()
    ea, gj = CFG.youngs_modulus * e.area, CFG.shear_modulus * e.polar_moment
    bar = np.array([[1.0, -1.0], [-1.0, 1.0]])
    cons = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0
    assert_matrix_close(k[np.ix_(AXIAL_DOFS, AXIAL_DOFS)], ea / l * bar)
    assert_matrix_close(k[np.ix_(TORSION_DOFS, TORSION_DOFS)], gj / l * bar)
    assert_matrix_close(m[np.ix_(AXIAL_DOFS, AXIAL_DOFS)], CFG.density * e.area * l * cons)
    assert_matrix_close(m[np.ix_(TORSION_DOFS, TORSION_DOFS)], CFG.density * e.polar_moment * l * cons)
    # axial, torsional and the two bending planes do not couple at all
    groups = [AXIAL_DOFS, TORSION_DOFS, PLANE_X2_DOFS, PLANE_X3_DOFS]
    for i, a in enumerate(groups):
        for b in groups[i + 1:]:
            assert np.all(k[np.ix_(a, b)] == 0.0) and np.all(m[np.ix_(a, b)] == 0.0)


def test_shear_free_consistent_translational_mass():
    l = 2.3
    e = make_element(length=l, shear_coefficient=0.0)
    expected = CFG.density * e.area * l / 420 * np.array([
        [156, 22 * l, 54, -13 * l],
        [22 * l, 4 * l ** 2, 13 * l, -3 * l ** 2],
        [54, 13 * l, 156, -22 * l],
        [-13 * l, -3 * l ** 2, -22 * l, 4 * l ** 2]])
    assert_matrix_close(plane_block(e.translational_mass()), expected)


def test_rayleigh_rotary_mass_and_its_switch():
    l = 2.3
    e = make_element(length=l, shear_coefficient=0.0)
    expected = CFG.density * e.second_moment / (30 * l) * np.array([
        [36, 3 * l, -36, 3 * l],
        [3 * l, 4 * l ** 2, -3 * l, -l ** 2],
        [-36, -3 * l, 36, -3 * l],
        [3 * l, -l ** 2, -3 * l, 4 * l ** 2]])
    assert_matrix_close(plane_block(e.rotary_mass()), expected)
    # Euler-Bernoulli: no rotary mass, the rest of the mass matrix unchanged
    eb = make_element(length=l, shear_coefficient=0.0, rotary_inertia=False)
    assert np.abs(eb.rotary_mass()).max() == 0.0
    assert_matrix_close(eb.mass_matrix(), e.mass_matrix() - e.rotary_mass(), rtol=1e-15)


def eb_geometric(p, l):
    return p / (30 * l) * np.array([
        [36, 3 * l, -36, 3 * l],
        [3 * l, 4 * l ** 2, -3 * l, -l ** 2],
        [-36, -3 * l, 36, -3 * l],
        [3 * l, -l ** 2, -3 * l, 4 * l ** 2]])


@pytest.mark.parametrize("length", [0.5, 2.3])
def test_euler_bernoulli_geometric_stiffness_constant_tension(length):
    p = 6.5e4  # N
    e = make_element(length=length, shear_coefficient=0.0, tension_start=p, tension_end=p)
    assert_matrix_close(plane_block(e.geometric_stiffness()), eb_geometric(p, length))
    # and it adds to the elastic part in the total stiffness
    expected = przemieniecki_bending(CFG.youngs_modulus * e.second_moment, 0.0, length) + eb_geometric(p, length)
    assert_matrix_close(plane_block(e.stiffness_matrix()), expected)


def test_geometric_stiffness_is_linear_in_the_nodal_tensions():
    # K_G(P1, P2) = K_G(P1, 0) + K_G(0, P2), and a uniform tension recovers the constant case
    l, p1, p2 = 2.3, 7.0e4, 3.0e4
    both = make_element(length=l, shear_coefficient=0.0, tension_start=p1, tension_end=p2).geometric_stiffness()
    top = make_element(length=l, shear_coefficient=0.0, tension_start=p1).geometric_stiffness()
    bottom = make_element(length=l, shear_coefficient=0.0, tension_end=p2).geometric_stiffness()
    assert_matrix_close(both, top + bottom)
    # closed form of int F(x) N'^T N' dx for F linear (E-B cubic Hermite), node-1 part
    # (F = P1 (1 - x/l)):  P1/(60 l) [[36, 0, -36, 6l], [0, 6l^2, 0, -l^2], ...]
    expected_top = p1 / (60 * l) * np.array([
        [36, 0, -36, 6 * l],
        [0, 6 * l ** 2, 0, -l ** 2],
        [-36, 0, 36, -6 * l],
        [6 * l, -l ** 2, -6 * l, 2 * l ** 2]])
    assert_matrix_close(plane_block(top), expected_top)
    # the trace of the x1-x2 block for a uniform tension: (P/30l)(72 + 8 l^2)
    uniform = make_element(length=l, shear_coefficient=0.0, tension_start=p1, tension_end=p1)
    trace = np.trace(plane_block(uniform.geometric_stiffness()))
    assert trace == pytest.approx(p1 / (30 * l) * (72 + 8 * l ** 2), rel=1e-12)


def lateral_rotation(alpha):
    """12 x 12 map of the element DOFs under a rotation by ``alpha`` about the beam axis x1:
    (u2, u3) and (theta2, theta3) rotate as vectors; axial and torsional DOFs stay."""
    c, s_ = math.cos(alpha), math.sin(alpha)
    rot = np.array([[c, -s_], [s_, c]])
    out = np.eye(12)
    for node in (0, 6):
        out[np.ix_([node + 1, node + 2], [node + 1, node + 2])] = rot   # (u2, u3)
        out[np.ix_([node + 4, node + 5], [node + 4, node + 5])] = rot   # (theta2, theta3)
    return out


@pytest.mark.parametrize("ks", [COLLAR_KS, 0.0])
def test_matrices_are_invariant_under_rotation_about_the_axis(ks):
    # An axisymmetric section has no preferred lateral direction: R^T A R = A for any rotation
    # about x1.  A wrong sign of the x1-x3 plane's rotation (theta2 = -du3/dx1) breaks it.
    e = make_element(shear_coefficient=ks, tension_start=5.0e4, tension_end=2.0e4)
    for alpha in (0.3, math.pi / 2, 2.0):
        r = lateral_rotation(alpha)
        for matrix in (e.mass_matrix(), e.stiffness_matrix()):
            assert_matrix_close(r.T @ matrix @ r, matrix, rtol=1e-13)
    # the check is sensitive: flipping the sign convention of theta2 breaks the invariance
    wrong = e.stiffness_matrix().copy()
    flip = np.ones(12)
    flip[[4, 10]] = -1.0
    wrong = wrong * np.outer(flip, flip)
    r = lateral_rotation(0.3)
    assert np.abs(r.T @ wrong @ r - wrong).max() > 1e-3 * np.abs(wrong).max()


@pytest.mark.parametrize("ks", [COLLAR_KS, 0.0])
def test_element_matrices_symmetric_and_mass_positive_definite(ks):
    e = make_element(shear_coefficient=ks, tension_start=1.0e5, tension_end=2.0e4)
    for matrix in (e.mass_matrix(), e.stiffness_matrix()):
        assert np.abs(matrix - matrix.T).max() <= 1e-13 * np.abs(matrix).max()
    assert np.linalg.eigvalsh(e.mass_matrix()).min() > 0
    # the u2-u2 entries of the plane block sum to the element mass rho A l
    u_block = plane_block(e.mass_matrix())[np.ix_([0, 2], [0, 2])]
    assert u_block.sum() == pytest.approx(e.mass, rel=1e-12)


# --- static cantilever ---------------------------------------------------------------------
@pytest.mark.parametrize("ks", [COLLAR_KS, 0.5])
@pytest.mark.parametrize("length", [1.0, 2.3, 23.0])
def test_cantilever_tip_deflection_one_element(ks, length):
    """Fixed-free single element, tip load P: delta = P L^3/(3EI) + P L/(k_s G A) exactly."""
    e = make_element(length=length, shear_coefficient=ks)
    k = e.stiffness_matrix()
    free = list(range(6, 12))        # node 1 clamped
    p = 1.0e4
    for dof, rot, rot_sign in ((7, 11, 1.0), (8, 10, -1.0)):   # u2 / theta3 and u3 / theta2
        load = np.zeros(12)
        load[dof] = p
        u = np.zeros(12)
        u[free] = np.linalg.solve(k[np.ix_(free, free)], load[free])
        ei, kga = CFG.youngs_modulus * e.second_moment, ks * CFG.shear_modulus * e.area
        expected = p * length ** 3 / (3 * ei) + p * length / kga
        assert u[dof] == pytest.approx(expected, rel=1e-10)
        assert p * length / kga > 1e-5 * expected   # shear part far above the 1e-10 tolerance
        # section rotation at the tip: P L^2 / (2 EI) (theta3 = +du2/dx, theta2 = -du3/dx)
        assert rot_sign * u[rot] == pytest.approx(p * length ** 2 / (2 * ei), rel=1e-10)


def test_cantilever_tip_deflection_without_shear():
    length, p = 2.3, 1.0e4
    e = make_element(length=length, shear_coefficient=0.0)
    k = e.stiffness_matrix()
    free = list(range(6, 12))
    load = np.zeros(12)
    load[7] = p
    u = np.linalg.solve(k[np.ix_(free, free)], load[free])
    assert u[1] == pytest.approx(p * length ** 3 / (3 * CFG.youngs_modulus * e.second_moment), rel=1e-10)


def test_rigid_body_motions_are_strain_free():
    """Translation and (shear-free) rotation produce no elastic forces in the element."""
    l = 2.3
    e = make_element(length=l)
    elastic = e.bending_stiffness() + e.shear_stiffness() + e.axial_stiffness() + e.torsional_stiffness()
    translation = np.zeros(12)
    translation[[0, 1, 2, 6, 7, 8]] = 1.0
    rotation = np.zeros(12)            # rotation about x3 through node 1: u2 = x, theta3 = 1
    rotation[[5, 11]] = 1.0
    rotation[7] = l
    scale = np.abs(elastic).max()
    assert np.abs(elastic @ translation).max() <= 1e-12 * scale
    assert np.abs(elastic @ rotation).max() <= 1e-12 * scale * l
    # the gravity tension, by contrast, resists the rotation: r^T K_G r = int F dx * theta^2
    loaded = make_element(length=l, tension_start=3.0e4, tension_end=1.0e4)
    assert rotation @ loaded.geometric_stiffness() @ rotation == pytest.approx(0.5 * (3.0e4 + 1.0e4) * l, rel=1e-12)
