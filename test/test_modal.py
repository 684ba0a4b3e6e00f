"""Assembled model and modal analysis against the thesis tables and closed forms.

Thesis: Mongkolcheep (2009), Tables 4.1 (frequency convergence), 4.6 (free-free modes and
damping ratios) and 4.7 (lowest axial / torsional / lateral frequencies vs. analytical).
"""
from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from drillstring_analysis.studies.reproduce import TABLE_4_1  # rows = mode 1..10, columns = ELEMENT_COUNTS [Hz]
from drillstring_sim.model.assembly import THETA1, THETA2, THETA3, U1, U2, U3, FiniteElementModel
from drillstring_sim.model.config import ModelConfig
from drillstring_sim.model.modal import ModalAnalysis, ModalModel, deflated_eigh, rayleigh_damping_ratio

ELEMENT_COUNTS = (4, 6, 8, 10, 12, 14)

#: Table 4.6: modes 1..5 of the 10-element model and their damping ratios.
TABLE_4_6_FREQUENCIES = (0.0, 0.2643, 2.1654, 5.8332, 11.3734)
TABLE_4_6_DAMPING = (0.0166, 0.1361, 0.3665, 0.7146)
#: Table 4.7: analytical lowest frequencies [Hz] (Blevins).
TABLE_4_7_AXIAL, TABLE_4_7_TORSIONAL, TABLE_4_7_LATERAL = 56.219, 34.869, 2.097
#: Free-free Euler-Bernoulli roots of cos(bL) cosh(bL) = 1 (Blevins, Table 8-1).
BETA_L_FREE_FREE_ROOTS = (4.7300407, 7.8532046, 10.9956078, 14.1371655)
BETA_L_FREE_FREE = BETA_L_FREE_FREE_ROOTS[0]
#: The three beam theories as configuration switches.
TIMOSHENKO = {}
RAYLEIGH = {"shear_coefficient": "none"}
EULER_BERNOULLI = {"shear_coefficient": "none", "rotary_inertia": False}


@functools.lru_cache(maxsize=None)
def model(**kwargs) -> ModalModel:
    return ModalModel(ModelConfig(**kwargs))


def free_matrices(fe: FiniteElementModel):
    return fe.free_mass, fe.free_stiffness


def collar_section(cfg: ModelConfig):
    d_o, d_i = cfg.collar_outer_diameter, cfg.collar_inner_diameter
    area = math.pi / 4 * (d_o ** 2 - d_i ** 2)
    second_moment = math.pi / 64 * (d_o ** 4 - d_i ** 4)
    return area, second_moment


def first_of_kind(analysis: ModalAnalysis, kind: str, plane: str | None = None) -> float:
    return next(m.frequency_hz for m in analysis.modes if m.kind == kind and (plane is None or m.plane == plane))


# --- Table 4.1 --------------------------------------------------------------------------------
def test_table_4_1_ten_elements():
    freqs = model(elements=10).analysis.distinct_frequencies_hz(10)
    assert len(freqs) == 10
    assert abs(freqs[0]) <= 1e-6                            # rigid translation
    np.testing.assert_allclose(freqs[1:], TABLE_4_1[1:, 3], rtol=5e-3)


@pytest.mark.parametrize("column, elements", list(enumerate(ELEMENT_COUNTS)))
def test_table_4_1_every_element_count(column, elements):
    freqs = np.array(model(elements=elements).analysis.distinct_frequencies_hz(10))
    assert abs(freqs[0]) <= 1e-6
    np.testing.assert_allclose(freqs[1:], TABLE_4_1[1:, column], rtol=5e-3)


def test_table_4_1_reproduced_far_inside_the_half_percent():
    """The model reproduces Table 4.1 to within 1.6e-4 Hz, far inside the 0.5 % spec.

    This is what pins the Cowper coefficient: with k_s = 0.8862 instead of 0.71402 the 10-element
    column is off by up to 0.04 Hz (8e-4 relative) and fails here, though it would pass the 0.5 %
    test.  The one outlier is 6 elements / mode 10 (the first axial mode): the model gives
    56.3802 Hz against the printed 56.3502 (0.053 %); 56.3802 lies on the exact discrete axial
    dispersion curve tested below, so the printed value looks like a transcription slip (8 -> 5)
    and gets its own tolerance.
    """
    got = np.array([model(elements=n).analysis.distinct_frequencies_hz(10) for n in ELEMENT_COUNTS]).T
    err = np.abs(got - TABLE_4_1)
    outlier = (10 - 1, ELEMENT_COUNTS.index(6))
    assert got[outlier] == pytest.approx(56.3802, abs=1e-4)
    err[outlier] = 0.0
    assert err.max() <= 2e-4         # Hz: two units of the table's last printed digit
    rel = err[1:] / TABLE_4_1[1:]
    assert rel[1:].max() < 3e-5      # flexible modes (>= 2 Hz): relative deviation below 3e-5


def test_pendulum_convergence_element_top():
    cfg_default = ModelConfig()
    assert cfg_default.gravity_tension == "element_top"
    pend = [first_of_kind(model(elements=n).analysis, "pendulum", "x2") for n in ELEMENT_COUNTS]
    np.testing.assert_allclose(pend, TABLE_4_1[1], rtol=5e-3)
    assert all(a > b for a, b in zip(pend, pend[1:]))        # falls with refinement, as tabulated
    # it is the second distinct frequency of each column
    assert [model(elements=n).analysis.distinct_frequencies_hz(2)[1] for n in ELEMENT_COUNTS] == pend


# --- gravity tension: element_top vs exact and the rigid-pendulum Rayleigh quotient -----------
def rigid_rotation_vector(fe: FiniteElementModel) -> np.ndarray:
    """Rigid rotation about the centre of mass in the x1-x2 plane, over all DOFs."""
    r = np.zeros(fe.n_dofs)
    x_cm = fe.node_x.mean()          # uniform mesh of a uniform collar
    r[U2::6] = fe.node_x - x_cm
    r[THETA3::6] = 1.0               # theta3 = +du2/dx1
    return r


def rigid_pendulum_omega_squared(cfg: ModelConfig) -> float:
    """Rayleigh quotient of the rigid rotation of a free-free bar hanging from its top.

    U_G = 1/2 theta^2 int_0^L F_G dx = 1/2 theta^2 rho A g L^2 / 2  (F_G = rho A g (L - x)),
    T   = 1/2 thetadot^2 (rho A L^3 / 12 + rho I L)                  (translation + rotary),
    so omega^2 = (rho A g L^2 / 2) / (rho A L^3 / 12 + rho I L).
    """
    area, second_moment = collar_section(cfg)
    rho, g, length = cfg.density, cfg.gravity, cfg.collar_length
    return (rho * area * g * length ** 2 / 2) / (rho * area * length ** 3 / 12 + rho * second_moment * length)


@pytest.mark.parametrize("elements", ELEMENT_COUNTS)
def test_rigid_rotation_energies_closed_form(elements):
    """r^T K r and r^T M r of the rigid rotation match the integrals exactly.

    With exact tension the stress stiffening integrates F_G(x) exactly; with element_top each
    element carries its top-node tension, so int F_G dx becomes rho A g L^2/2 (1 + 1/n): the
    overestimate that makes Table 4.1's pendulum frequency fall like sqrt(1 + 1/n).
    """
    area, second_moment = collar_section(ModelConfig())
    cfg = ModelConfig(elements=elements, gravity_tension="exact")
    fe = model(elements=elements, gravity_tension="exact").fe
    r = rigid_rotation_vector(fe)
    rho, g, length = cfg.density, cfg.gravity, cfg.collar_length
    inertia = rho * area * length ** 3 / 12 + rho * second_moment * length
    assert r @ fe.mass_matrix @ r == pytest.approx(inertia, rel=1e-9)
    assert r @ fe.stiffness_matrix @ r == pytest.approx(rho * area * g * length ** 2 / 2, rel=1e-9)
    fe_top = model(elements=elements).fe
    assert r @ fe_top.stiffness_matrix @ r == pytest.approx(
        rho * area * g * length ** 2 / 2 * (1 + 1 / elements), rel=1e-9)


def test_exact_tension_pendulum_against_rigid_pendulum_bound():
    cfg = ModelConfig(gravity_tension="exact")
    bound_hz = math.sqrt(rigid_pendulum_omega_squared(cfg)) / (2 * math.pi)
    assert bound_hz == pytest.approx(0.25459, abs=1e-5)
    pend = np.array([first_of_kind(model(elements=n, gravity_tension="exact").analysis, "pendulum", "x2")
                     for n in ELEMENT_COUNTS])
    # mesh independent: the tension is integrated exactly and the mode is almost rigid
    assert np.ptp(pend) / pend.mean() < 1e-3
    # The rigid rotation is in the FE trial space and M-orthogonal to the rigid translation, so
    # by Rayleigh-Ritz the FE pendulum frequency (the lowest non-zero one) cannot exceed the
    # rigid-body Rayleigh quotient.  It lies slightly below it because the true mode is not
    # rigid: the collar bends a little (tension is largest at the top, so it kinks where the
    # gravity stiffness is high), lowering the potential energy per unit kinetic energy.
    assert np.all(pend <= bound_hz * (1 + 1e-12))
    assert np.all(pend >= 0.98 * bound_hz)
    # Regression value: this model's exact-tension pendulum at 10 elements (first computed with
    # the element code of commit 9e070b5; not in the thesis, which tabulates element_top only).
    assert pend[ELEMENT_COUNTS.index(10)] == pytest.approx(0.2518, abs=1e-4)
    # ~5 % below the thesis's element_top value at 10 elements
    top10 = first_of_kind(model(elements=10).analysis, "pendulum", "x2")
    assert 0.04 < 1 - pend[ELEMENT_COUNTS.index(10)] / top10 < 0.06
    # element_top obeys the analogous bound with its (1 + 1/n) tension integral
    for n in ELEMENT_COUNTS:
        top = first_of_kind(model(elements=n).analysis, "pendulum", "x2")
        assert bound_hz * 0.98 * math.sqrt(1 + 1 / n) <= top <= bound_hz * math.sqrt(1 + 1 / n)


def test_gravity_tension_profile():
    cfg = ModelConfig()
    fe = model().fe
    area, _ = collar_section(cfg)
    expected = cfg.density * area * cfg.gravity * (cfg.collar_length - fe.node_x)
    np.testing.assert_allclose(fe.gravity_tension_at_nodes(), expected, rtol=1e-12, atol=1e-9 * expected[0])
    assert fe.gravity_tension_at_nodes()[-1] == 0.0                      # free bottom end
    assert fe.gravity_tension_at_nodes()[0] == pytest.approx(cfg.collar_mass * cfg.gravity, rel=1e-12)
    # element_top: each element's tension is its top-node value, constant along it
    for i, e in enumerate(fe.elements):
        assert e.tension_start == e.tension_end == pytest.approx(expected[i], rel=1e-12)
    for i, e in enumerate(model(gravity_tension="exact").fe.elements):
        assert (e.tension_start, e.tension_end) == pytest.approx((expected[i], expected[i + 1]), rel=1e-12, abs=1e-6)


# --- Table 4.7: axial, torsional, lateral vs closed forms -------------------------------------
def test_table_4_7_closed_forms_match_thesis():
    cfg = ModelConfig()
    axial = math.sqrt(cfg.youngs_modulus / cfg.density) / (4 * cfg.collar_length)
    torsional = math.sqrt(cfg.shear_modulus / cfg.density) / (4 * cfg.collar_length)
    assert axial == pytest.approx(TABLE_4_7_AXIAL, rel=1e-4)           # 56.2195
    assert torsional == pytest.approx(TABLE_4_7_TORSIONAL, rel=1e-4)   # 34.8659
    area, second_moment = collar_section(cfg)
    lateral = BETA_L_FREE_FREE ** 2 / (2 * math.pi * cfg.collar_length ** 2) * math.sqrt(
        cfg.youngs_modulus * second_moment / (cfg.density * area))
    assert round(lateral, 3) == TABLE_4_7_LATERAL                      # 2.09732


def test_table_4_7_axial_and_torsional():
    """Fixed-free bar: f = c / (4 L) with c = sqrt(E/rho) (axial) or sqrt(G/rho) (torsion).

    NOTE: the thesis's software column gives 56.568 Hz for the axial mode, which does not follow
    from its own model: the 10-element FE gives 56.277 Hz here, converging to 56.219 from above
    (consistent-mass linear elements).  We do not tune to 56.568.  Its torsional 34.902 Hz is the
    10-element FE value (34.9017 here).
    """
    cfg = ModelConfig()
    analysis = model().analysis
    c_axial = math.sqrt(cfg.youngs_modulus / cfg.density)
    c_torsion = math.sqrt(cfg.shear_modulus / cfg.density)
    axial_exact, torsion_exact = c_axial / (4 * cfg.collar_length), c_torsion / (4 * cfg.collar_length)
    axial, torsion = first_of_kind(analysis, "axial"), first_of_kind(analysis, "torsional")
    assert axial == pytest.approx(axial_exact, rel=1e-2)
    assert torsion == pytest.approx(torsion_exact, rel=1e-2)
    assert axial > axial_exact and torsion > torsion_exact            # upper bounds
    assert torsion == pytest.approx(34.902, abs=1e-3)                 # thesis software value
    assert axial == pytest.approx(56.277, abs=1e-3)
    assert abs(axial - 56.568) > 0.25                                  # not the printed figure


@pytest.mark.parametrize("elements", (4, 10, 14))
@pytest.mark.parametrize("kind", ("axial", "torsional"))
def test_axial_torsional_exact_discrete_dispersion(kind, elements):
    """n linear consistent-mass elements, fixed-free: omega^2 = 6 c^2/h^2 (1 - cos t)/(2 + cos t)
    with t = (2k - 1) pi / (2n): the discrete solution in closed form, for every mode k."""
    cfg = ModelConfig(elements=elements)
    analysis = model(elements=elements).analysis
    c2 = (cfg.youngs_modulus if kind == "axial" else cfg.shear_modulus) / cfg.density
    h = cfg.collar_length / elements
    got = np.array([m.omega for m in analysis.modes if m.kind == kind])
    assert len(got) == elements
    t = (2 * np.arange(1, elements + 1) - 1) * np.pi / (2 * elements)
    expected = np.sqrt(6 * c2 / h ** 2 * (1 - np.cos(t)) / (2 + np.cos(t)))
    np.testing.assert_allclose(got, expected, rtol=1e-9)


def test_table_4_7_lateral_free_free():
    cfg = ModelConfig(gravity=0.0)
    area, second_moment = collar_section(cfg)
    eb = BETA_L_FREE_FREE ** 2 / (2 * math.pi * cfg.collar_length ** 2) * math.sqrt(
        cfg.youngs_modulus * second_moment / (cfg.density * area))
    assert eb == pytest.approx(TABLE_4_7_LATERAL, abs=5e-4)       # the thesis's analytical value
    timoshenko = first_of_kind(model(gravity=0.0).analysis, "flexible", "x2")
    assert timoshenko == pytest.approx(eb, rel=1e-3)
    assert timoshenko < eb             # shear flexibility and rotary inertia both lower it


def free_free_lateral_hz(count: int = 4, elements: int = 40, **theory) -> np.ndarray:
    """Lowest ``count`` flexible x1-x2 frequencies of the weightless collar [Hz]."""
    analysis = model(gravity=0.0, elements=elements, **theory).analysis
    return np.array([m.frequency_hz for m in analysis.modes if m.kind == "flexible" and m.plane == "x2"][:count])


def euler_bernoulli_free_free_hz(cfg: ModelConfig) -> np.ndarray:
    area, second_moment = collar_section(cfg)
    beta_l = np.array(BETA_L_FREE_FREE_ROOTS)
    return beta_l ** 2 / (2 * math.pi * cfg.collar_length ** 2) * math.sqrt(
        cfg.youngs_modulus * second_moment / (cfg.density * area))


def test_euler_bernoulli_free_free_closed_form():
    exact = euler_bernoulli_free_free_hz(ModelConfig())
    got = free_free_lateral_hz(**EULER_BERNOULLI)
    np.testing.assert_allclose(got, exact, rtol=2e-5)     # 40 elements: 1.5e-7 ... 1.1e-5
    # the consistent cubic Hermite element converges as h^4 from above: halving the element
    # length divides the error by about 16 (measured 14.3 ... 15.5 from 10 to 20 elements)
    coarse, fine = (free_free_lateral_hz(elements=n, **EULER_BERNOULLI) for n in (10, 20))
    assert np.all(coarse > fine) and np.all(fine > got) and np.all(got > exact)
    ratio = (coarse - exact) / (fine - exact)
    assert np.all((13.0 < ratio) & (ratio < 17.0))


def test_rayleigh_beam_is_the_rotary_inertia_rayleigh_quotient():
    """Rayleigh / Euler-Bernoulli frequency ratio against first-order perturbation theory.

    Adding rotary inertia rho I to the kinetic energy of the exact E-B mode phi gives
    omega_R^2 = omega_EB^2 / (1 + r^2 int phi'^2 / int phi^2), r^2 = I / A; the error of that
    estimate is second order in r^2 beta^2 (<= 1e-6 here), the effect itself 1.7e-4 ... 1e-3.
    """
    cfg = ModelConfig()
    length = cfg.collar_length
    area, second_moment = collar_section(cfg)
    predicted = []
    for beta_l in BETA_L_FREE_FREE_ROOTS:
        b = beta_l / length
        sigma = (math.cosh(beta_l) - math.cos(beta_l)) / (math.sinh(beta_l) - math.sin(beta_l))
        x = np.linspace(0.0, length, 4001)
        phi = np.cosh(b * x) + np.cos(b * x) - sigma * (np.sinh(b * x) + np.sin(b * x))
        slope = b * (np.sinh(b * x) - np.sin(b * x) - sigma * (np.cosh(b * x) + np.cos(b * x)))
        ratio = scipy.integrate.simpson(slope ** 2, x=x) / scipy.integrate.simpson(phi ** 2, x=x)
        predicted.append(1.0 / math.sqrt(1.0 + second_moment / area * ratio))
    got = free_free_lateral_hz(**RAYLEIGH) / free_free_lateral_hz(**EULER_BERNOULLI)
    effect = 1.0 - np.array(predicted)
    assert effect.min() > 1e-4
    np.testing.assert_allclose(1.0 - got, effect, rtol=1e-3)


@pytest.mark.parametrize("elements", [10, 40])
def test_timoshenko_below_rayleigh_below_euler_bernoulli(elements):
    t, r, eb = (free_free_lateral_hz(elements=elements, **theory)
                for theory in (TIMOSHENKO, RAYLEIGH, EULER_BERNOULLI))
    assert np.all(t < r) and np.all(r < eb)


# --- Table 4.6: damping ratios ------------------------------------------------------------------
def test_table_4_6_damping_ratios():
    m = model()
    assert (m.cfg.rayleigh_alpha, m.cfg.rayleigh_beta) == (0.0, 0.02)
    distinct = m.analysis.distinct_frequencies_hz(5)
    np.testing.assert_allclose(distinct[1:], TABLE_4_6_FREQUENCIES[1:], rtol=5e-4)
    # retained modes come in x2/x3 pairs: Table 4.6's modes 2..5 are retained 3, 5, 7, 9
    zeta = m.damping_ratio[[2, 4, 6, 8]]
    np.testing.assert_allclose(zeta, TABLE_4_6_DAMPING, rtol=2e-2)
    np.testing.assert_allclose(zeta, 0.02 * m.omega[[2, 4, 6, 8]] / 2, rtol=1e-14)
    np.testing.assert_allclose(m.damping_ratio[[3, 5, 7, 9]], zeta, rtol=1e-14)   # pairs equal
    assert np.all(np.isnan(m.damping_ratio[:2]))                                  # rigid translation
    np.testing.assert_allclose(m.modal_damping, 0.02 * m.omega ** 2, rtol=1e-14)


def test_rayleigh_damping_with_alpha():
    m = model(rayleigh_alpha=0.3, rayleigh_beta=0.01)
    np.testing.assert_allclose(m.modal_damping, 0.3 + 0.01 * m.omega ** 2, rtol=1e-14)
    w = m.omega[2:]
    np.testing.assert_allclose(m.damping_ratio[2:], 0.3 / (2 * w) + 0.01 * w / 2, rtol=1e-14)
    assert rayleigh_damping_ratio(2.0, 0.3, 0.01) == pytest.approx((0.3 + 0.04) / 4, rel=1e-15)
    assert math.isnan(rayleigh_damping_ratio(0.0, 0.3, 0.01))


# --- mass, symmetry, definiteness ---------------------------------------------------------------
@pytest.mark.parametrize("kwargs", [{}, {"elements": 7}, {"shear_coefficient": "none"}])
def test_total_mass_from_mass_matrix(kwargs):
    fe = model(**kwargs).fe
    m_total = fe.cfg.density * fe.cfg.collar_area * fe.cfg.collar_length
    mass = fe.mass_matrix
    for comp in (U1, U2, U3):
        block = mass[comp::6, comp::6]
        assert block.sum() == pytest.approx(m_total, rel=1e-9)          # sum of the u-u block
        r = np.zeros(fe.n_dofs)
        r[comp::6] = 1.0
        assert r @ mass @ r == pytest.approx(m_total, rel=1e-9)         # r^T M r
    # the torsional block carries the polar mass moment rho J L
    _, second_moment = collar_section(fe.cfg)
    assert mass[THETA1::6, THETA1::6].sum() == pytest.approx(
        fe.cfg.density * 2 * second_moment * fe.cfg.collar_length, rel=1e-9)


def test_total_mass_with_drillpipe():
    cfg = ModelConfig(drillpipe_length=100.0)
    fe = model(drillpipe_length=100.0).fe
    pipe_area = math.pi / 4 * (cfg.drillpipe_outer_diameter ** 2 - cfg.drillpipe_inner_diameter ** 2)
    total = cfg.collar_mass + cfg.density * pipe_area * 100.0
    for comp in (U1, U2, U3):
        assert fe.mass_matrix[comp::6, comp::6].sum() == pytest.approx(total, rel=1e-9)
    assert fe.total_length == pytest.approx(123.0, rel=1e-15)
    assert fe.collar_top_x == pytest.approx(100.0, rel=1e-15)
    assert fe.gravity_tension_at_nodes()[0] == pytest.approx(total * cfg.gravity, rel=1e-12)


@pytest.mark.parametrize("kwargs", [{}, {"gravity_tension": "exact"}, {"gravity": 0.0},
                                    {"drillpipe_length": 100.0}])
def test_matrices_symmetric_and_mass_positive_definite(kwargs):
    fe = model(**kwargs).fe
    for matrix in (fe.mass_matrix, fe.stiffness_matrix):
        assert np.abs(matrix - matrix.T).max() <= 1e-12 * np.abs(matrix).max()
    np.linalg.cholesky(fe.free_mass)               # raises LinAlgError unless positive definite
    assert np.linalg.eigvalsh(fe.free_mass).min() > 0


def generalized_eigenvalues(fe: FiniteElementModel) -> np.ndarray:
    """Independent, non-deflated eigenvalues omega^2 of the free-DOF problem."""
    return scipy.linalg.eigh(fe.free_stiffness, fe.free_mass, eigvals_only=True)


@pytest.mark.parametrize("kwargs, zero_modes", [({}, 2), ({"gravity_tension": "exact"}, 2),
                                                ({"gravity": 0.0}, 4), ({"drillpipe_length": 100.0}, 0)])
def test_stiffness_semidefinite_with_expected_rigid_modes(kwargs, zero_modes):
    m = model(**kwargs)
    lam = generalized_eigenvalues(m.fe)
    tol = 1e-12 * lam.max()
    assert lam.min() >= -tol                                  # positive semi-definite
    assert np.sum(np.abs(lam) <= tol) == zero_modes
    assert lam[zero_modes] > 1e3 * tol                        # the next one is clearly non-zero
    # the modal analysis agrees, and its rigid modes are exactly zero
    rigid = [mode for mode in m.analysis.modes if mode.omega == 0.0]
    assert len(rigid) == zero_modes
    assert all(mode.plane in ("x2", "x3") for mode in rigid)
    np.testing.assert_allclose(sorted(mode.omega ** 2 for mode in m.analysis.modes), lam,
                               rtol=1e-8, atol=tol)


def test_rigid_mode_kinds():
    with_gravity = model().analysis.lateral_modes
    assert [(mode.kind, mode.plane) for mode in with_gravity[:4]] == [
        ("translation", "x2"), ("translation", "x3"), ("pendulum", "x2"), ("pendulum", "x3")]
    assert with_gravity[2].omega > 0 and with_gravity[2].omega == with_gravity[3].omega
    no_gravity = model(gravity=0.0).analysis.lateral_modes
    assert all(mode.omega == 0.0 for mode in no_gravity[:4])
    assert sorted((mode.kind, mode.plane) for mode in no_gravity[:4]) == [
        ("rotation", "x2"), ("rotation", "x3"), ("translation", "x2"), ("translation", "x3")]
    assert no_gravity[4].kind == "flexible" and no_gravity[4].omega > 0
    # rigid vectors are in the null space of K (to round-off)
    fe = model(gravity=0.0).fe
    k = fe.free_stiffness
    for mode in no_gravity[:4]:
        assert np.linalg.norm(k @ mode.shape) <= 1e-10 * np.linalg.norm(k, 2) * np.linalg.norm(mode.shape)
    assert not any(mode.omega == 0.0 for mode in model(drillpipe_length=100.0).analysis.modes)


@pytest.mark.parametrize("kwargs", [{}, {"gravity": 0.0}, {"gravity_tension": "exact"},
                                    {"drillpipe_length": 100.0}, {"modes": 9}, {"modes": 44}])
def test_orthonormality(kwargs):
    m = model(**kwargs)
    mass, stiffness = free_matrices(m.fe)
    # retained modes (ModalModel)
    phi, omega = m.shapes, m.omega
    assert phi.shape == (len(m.fe.free_dofs), m.cfg.modes)
    np.testing.assert_allclose(phi.T @ mass @ phi, np.eye(m.n_modes), rtol=0, atol=1e-9)
    np.testing.assert_allclose(phi.T @ stiffness @ phi, np.diag(omega ** 2), rtol=0, atol=1e-9 * omega.max() ** 2)
    # every mode of the analysis, all kinds together: a complete M-orthonormal basis
    modes = m.analysis.modes
    phi = np.column_stack([mode.shape for mode in modes])
    omega = np.array([mode.omega for mode in modes])
    assert phi.shape == (len(m.fe.free_dofs),) * 2
    np.testing.assert_allclose(phi.T @ mass @ phi, np.eye(len(modes)), rtol=0, atol=1e-9)
    np.testing.assert_allclose(phi.T @ stiffness @ phi, np.diag(omega ** 2), rtol=0, atol=1e-9 * omega.max() ** 2)


def test_lateral_pairs_exactly_degenerate_and_pure():
    analysis = model().analysis
    fe = model().fe
    x2 = [mode for mode in analysis.lateral_modes if mode.plane == "x2"]
    x3 = [mode for mode in analysis.lateral_modes if mode.plane == "x3"]
    assert len(x2) == len(x3) == 2 * fe.n_nodes
    # the x3 modes are mapped from x2 (theta2 = -du3/dx1), not solved: check that each is an
    # eigenvector of the assembled x1-x3 block itself, K phi = omega^2 M phi
    mass, stiffness = free_matrices(fe)
    norm_k, norm_m = np.linalg.norm(stiffness, 2), np.linalg.norm(mass, 2)
    for mode in x3:
        residual = np.linalg.norm(stiffness @ mode.shape - mode.omega ** 2 * (mass @ mode.shape))
        # A backward-stable eigensolver leaves a residual of order n u (||K|| + w^2 ||M||) ||phi||
        # (||K|| ~ 1.3e10 N/m: cond(K) ~ 3e17 makes ||K phi|| of the low modes no scale);
        # measured up to 0.5 u (...).  A wrong mapping leaves ~||K phi|| (>= 66 N for the flexible modes).
        bound = len(mode.shape) * np.finfo(float).eps * (norm_k + mode.omega ** 2 * norm_m) * np.linalg.norm(mode.shape)
        assert residual <= bound
    i2, i3 = fe.free_dofs_of((U2, THETA3)), fe.free_dofs_of((U3, THETA2))
    for a, b in zip(x2, x3):
        assert np.all(np.delete(a.shape, i2) == 0.0) and np.all(np.delete(b.shape, i3) == 0.0)
    for mode in analysis.modes:
        if mode.kind == "axial":
            assert np.all(np.delete(mode.shape, fe.free_dofs_of((U1,))) == 0.0)
    assert sum(mode.kind == "axial" for mode in analysis.modes) == fe.cfg.elements
    assert sum(mode.kind == "torsional" for mode in analysis.modes) == fe.cfg.elements


# --- convergence --------------------------------------------------------------------------------
def test_monotonic_convergence_with_elements():
    flexible = np.array([[m.frequency_hz for m in model(elements=n).analysis.lateral_modes
                          if m.kind == "flexible" and m.plane == "x2"][:4] for n in ELEMENT_COUNTS])
    torsion = np.array([first_of_kind(model(elements=n).analysis, "torsional") for n in ELEMENT_COUNTS])
    assert np.all(np.diff(flexible, axis=0) < 0), flexible
    assert np.all(np.diff(torsion) < 0), torsion
    # converging: successive changes shrink
    assert np.all(np.abs(np.diff(flexible[:, 0]))[1:] < np.abs(np.diff(flexible[:, 0]))[:-1])
    np.testing.assert_allclose(flexible[-1], [2.1635, 5.8306, 11.3638, 18.7373], rtol=1e-4)


# --- mode selection -----------------------------------------------------------------------------
@pytest.mark.parametrize("count", [8, 9, 10, 11, 12])
def test_mode_selection_sorted_across_planes(count):
    m = model(modes=count)
    assert m.n_modes == count and m.shapes.shape[1] == count
    assert np.all(np.diff(m.omega) >= 0)
    all_lateral = np.sort([mode.omega for mode in m.analysis.lateral_modes])
    np.testing.assert_array_equal(m.omega, all_lateral[:count])       # the lowest ones, any plane
    assert [mode.plane for mode in m.retained] == ["x2", "x3"] * (count // 2) + ["x2"] * (count % 2)


def test_nine_modes_ends_with_x2_plane_fifth_distinct_frequency():
    last = model(modes=9).retained[-1]
    assert (last.kind, last.plane) == ("flexible", "x2")
    assert last.frequency_hz == pytest.approx(11.3734, rel=5e-4)


def test_ten_mode_kinds_and_planes():
    m = model(modes=10)
    assert [mode.kind for mode in m.retained] == ["translation"] * 2 + ["pendulum"] * 2 + ["flexible"] * 6
    assert [mode.plane for mode in m.retained] == ["x2", "x3"] * 5
    np.testing.assert_allclose([s["frequency_hz"] for s in m.summary()][2::2], TABLE_4_1[1:5, 3], rtol=5e-4)
    assert [s["damping_ratio"] for s in m.summary()][:2] == [None, None]


def test_too_many_modes_rejected():
    with pytest.raises(ValueError) as err:
        ModalModel(ModelConfig(elements=4).replace(modes=21))
    assert str(err.value).startswith("modes:")
    assert model(elements=4, modes=20).n_modes == 20           # all lateral modes of 5 nodes


def test_config_rejects_more_modes_than_exist_with_drillpipe():
    exist = len(model(drillpipe_length=100.0).analysis.lateral_modes)
    assert exist == 4 * (10 + 10)
    with pytest.raises(ValueError):
        ModelConfig(drillpipe_length=100.0, modes=exist + 1)


def test_drillpipe_mode_count_error_still_names_modes():
    with pytest.raises(ValueError) as err:
        ModalModel(ModelConfig(drillpipe_length=100.0, modes=81))
    assert str(err.value).startswith("modes:")


# --- deflated_eigh ------------------------------------------------------------------------------
def test_deflated_eigh_spring_chain():
    """Free-free chain of 3 unit masses and unit springs: omega^2 = 0, 1, 3 exactly."""
    k = np.array([[1.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]])
    m = np.eye(3)
    rigid = np.array([[1.0, 1.0, 1.0], [1.0, 0.0, -1.0]]).T      # second is not in the null space
    omega, phi, count = deflated_eigh(k, m, rigid)
    assert count == 1 and omega[0] == 0.0
    np.testing.assert_allclose(omega ** 2, [0.0, 1.0, 3.0], atol=1e-14)
    np.testing.assert_allclose(phi.T @ m @ phi, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(np.abs(phi[:, 0]), np.full(3, 1 / math.sqrt(3)), rtol=1e-14)
    omega2, _, count2 = deflated_eigh(k, 2 * m, None)             # no deflation
    assert count2 == 0
    np.testing.assert_allclose(omega2 ** 2, [0.0, 0.5, 1.5], atol=1e-12)
