"""Force laws of the drill-collar model (thesis §2.2) against their closed forms, the analytic
Jacobians against central finite differences, the switches, and the friction regularisation."""
from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring_sim.dynamics import forces
from drillstring_sim.dynamics.modal_system import KernelSystem, ModalSystem, modal_jacobian, modal_rhs
from drillstring_sim.integration import stepper
from drillstring_sim.model.config import ModelConfig

CFG = ModelConfig()
P = forces.force_parameters(CFG)
OMEGA_40_RPM = stepper.rpm_to_rad_s(40.0)          # rad/s
#: c_f = rho_f C_d D_c L / 2 for Table 3.1 (1500 * 1 * 0.2286 * 23 / 2) [kg/m]
TABLE_3_1_FLUID_DAMPING = 3943.35
#: Central differences: step relative to each variable's scale, and the accepted error.
FD_RELATIVE_STEP = 1e-6
JACOBIAN_RTOL = 1e-6
RNG_SEED = 20090801


def params(**changes) -> np.ndarray:
    return forces.force_parameters(CFG.replace(**changes))


def tangential(ux, uy, fx, fy):
    """Force component along e_t = (-uy, ux) / r (counter-clockwise) [N]."""
    return (-uy * fx + ux * fy) / math.hypot(ux, uy)


def radial(ux, uy, fx, fy):
    """Force component along e_r = (ux, uy) / r [N]."""
    return (ux * fx + uy * fy) / math.hypot(ux, uy)


def contact_force(ux, uy, vx, vy, omega, p):
    """Stabilizer force minus its damper part: the wellbore's spring and friction [N]."""
    fx, fy = forces.stabilizer_force(ux, uy, vx, vy, omega, True, p)
    c = p[forces.P_STAB_DAMPING]
    return fx + c * vx, fy + c * vy


# --- imbalance and drag ---------------------------------------------------------------------------
@pytest.mark.parametrize("theta", [0.0, 0.7, 2.5, -1.9])
def test_imbalance_is_me_e0_omega_squared_along_the_spindle_angle(theta):
    fx, fy = forces.imbalance_force(theta, OMEGA_40_RPM, P)
    magnitude = CFG.imbalance_mass * CFG.eccentricity * OMEGA_40_RPM ** 2      # 1464.9 N
    assert math.hypot(fx, fy) == pytest.approx(magnitude, rel=1e-14)
    assert math.atan2(fy, fx) == pytest.approx(math.atan2(math.sin(theta), math.cos(theta)), abs=1e-14)
    assert magnitude == pytest.approx(6587.0 * 0.0127 * (40 * 2 * math.pi / 60) ** 2, rel=1e-14)


def test_fluid_damping_coefficient_of_table_3_1():
    assert CFG.fluid_damping_coefficient == pytest.approx(TABLE_3_1_FLUID_DAMPING, rel=1e-12)
    assert P[forces.P_DRAG] == CFG.fluid_damping_coefficient


def test_velocity_squared_drag_opposes_the_velocity():
    ux, uy, vx, vy = 0.03, -0.01, 0.4, -0.3
    fx, fy = forces.drag_force(ux, uy, vx, vy, P)
    speed = math.hypot(vx, vy)
    assert (fx, fy) == pytest.approx((-TABLE_3_1_FLUID_DAMPING * speed * vx,
                                      -TABLE_3_1_FLUID_DAMPING * speed * vy), rel=1e-12)
    assert math.hypot(fx, fy) == pytest.approx(TABLE_3_1_FLUID_DAMPING * speed ** 2, rel=1e-12)


def test_printed_drag_law_is_minus_cf_times_radius_times_velocity():
    ux, uy, vx, vy = 0.03, -0.04, 0.4, -0.3
    fx, fy = forces.drag_force(ux, uy, vx, vy, params(drag_law="printed"))
    r = 0.05
    assert (fx, fy) == pytest.approx((-TABLE_3_1_FLUID_DAMPING * r * vx, -TABLE_3_1_FLUID_DAMPING * r * vy),
                                     rel=1e-12)


def test_midspan_force_is_imbalance_plus_drag():
    # Table 3.1 by hand: m_e e0 = 6587 kg x 0.0127 m along theta, -c_f |v| v against the velocity.
    ux, uy, vx, vy = 0.02, 0.01, -0.3, 0.2
    theta = 1.1
    amplitude = 6587.0 * 0.0127 * OMEGA_40_RPM ** 2
    speed = math.hypot(vx, vy)
    expected = (amplitude * math.cos(theta) - TABLE_3_1_FLUID_DAMPING * speed * vx,
                amplitude * math.sin(theta) - TABLE_3_1_FLUID_DAMPING * speed * vy)
    assert forces.midspan_force(ux, uy, vx, vy, theta, OMEGA_40_RPM, P) == pytest.approx(expected, rel=1e-12)


# --- stabilizer: damper, contact, friction -------------------------------------------------------
def test_damper_is_minus_cd_v_out_of_contact():
    fx, fy = forces.stabilizer_force(0.01, 0.005, 0.2, -0.7, OMEGA_40_RPM, False, P)
    assert (fx, fy) == pytest.approx((-300.0 * 0.2, 300.0 * 0.7), rel=1e-14)


def test_contact_spring_is_kb_times_penetration_radially_inward():
    angle, penetration = 0.8, 2.0e-4
    r = CFG.clearance + penetration
    ux, uy = r * math.cos(angle), r * math.sin(angle)
    # Zero tangential velocity and no friction: the wall force is the radial spring only.
    fx, fy = contact_force(ux, uy, 0.0, 0.0, OMEGA_40_RPM, params(friction=False))
    assert radial(ux, uy, fx, fy) == pytest.approx(-1.0e8 * penetration, rel=1e-9)     # -20 kN
    assert tangential(ux, uy, fx, fy) == pytest.approx(0.0, abs=1e-9)


def stabilizer_only_rhs(ux, uy, vx, vy, flag, p):
    """modal_rhs with identity maps at the upper stabilizer: returns its force [N] (flag logic)."""
    n = 2
    maps = np.zeros((3, 2, n))
    maps[1] = np.eye(2)
    z = np.array([ux, uy, vx, vy, 0.0])
    out = np.zeros(5)
    modal_rhs(z, OMEGA_40_RPM, np.array([flag, 0], dtype=np.int64), KernelSystem(np.zeros(n), np.zeros(n), maps, p),
              out)
    return out[n], out[n + 1]


def test_contact_flag_logic():
    s0 = CFG.clearance
    damper = (-300.0 * 0.1, -300.0 * 0.2)
    # Read off the state (flag -1): no wall force for r < s0 and at r = s0 exactly.
    assert stabilizer_only_rhs(0.9 * s0, 0.0, 0.1, 0.2, -1, P) == pytest.approx(damper, rel=1e-14)
    assert stabilizer_only_rhs(s0, 0.0, 0.1, 0.2, -1, P) == pytest.approx(damper, rel=1e-14)
    # ... and the spring beyond it.
    fx, _ = stabilizer_only_rhs(s0 + 1e-4, 0.0, 0.0, 0.0, -1, params(friction=False))
    assert fx == pytest.approx(-1.0e8 * 1e-4, rel=1e-9)
    # The integrator's flag wins over the displacement: 0 = free even beyond s0, 1 = the spring's
    # smooth extension (a pull of k_b (r - s0) < 0 just inside the clearance).
    assert stabilizer_only_rhs(s0 + 1e-4, 0.0, 0.1, 0.2, 0, P) == pytest.approx(damper, rel=1e-14)
    fx, _ = stabilizer_only_rhs(s0 - 1e-6, 0.0, 0.0, 0.0, 1, params(friction=False))
    assert fx == pytest.approx(1.0e8 * 1e-6, rel=1e-6)


def friction_state(whirl_speed, angle=0.4, penetration=1e-4, radial_speed=0.05):
    """(ux, uy, vx, vy) at r = s0 + penetration whirling at whirl_speed [rad/s]."""
    r = CFG.clearance + penetration
    c, s = math.cos(angle), math.sin(angle)
    v_t = r * whirl_speed
    return r * c, r * s, radial_speed * c - v_t * s, radial_speed * s + v_t * c


def whirl_friction(whirl_speed):
    """(tangential, radial) wall force [N] at 1e-4 m penetration (F_n = 1e4 N) whirling at whirl_speed."""
    ux, uy, vx, vy = friction_state(whirl_speed)
    fx, fy = contact_force(ux, uy, vx, vy, OMEGA_40_RPM, P)
    return tangential(ux, uy, fx, fy), radial(ux, uy, fx, fy)


@pytest.mark.parametrize("whirl_speed", [4.0, -4.0, 25.0])
def test_whirl_friction_saturates_at_mu_fn_against_the_whirl(whirl_speed):
    # |q| >= 80 q_s: the regularised sign is 1 to within 1e-69.
    normal = 1.0e8 * 1e-4
    f_t, f_r = whirl_friction(whirl_speed)
    assert f_r == pytest.approx(-normal, rel=1e-9)
    assert f_t == pytest.approx(-math.copysign(0.2 * normal, whirl_speed), rel=1e-12)


def test_whirl_friction_is_a_smooth_odd_sign_with_slope_mu_fn_over_the_scale():
    # Near zero whirl the friction is linear, -mu F_n q / q_s (tanh x = x - x^3/3: 3e-5 relative
    # at q = q_s / 100); halfway to saturation at q = q_s artanh(1/2); odd and increasing in |q|.
    normal, scale = 1.0e8 * 1e-4, CFG.friction_whirl_scale
    small = 0.01 * scale
    assert whirl_friction(small)[0] == pytest.approx(-0.2 * normal * 0.01, rel=1e-4)
    assert whirl_friction(scale * math.atanh(0.5))[0] == pytest.approx(-0.1 * normal, rel=1e-9)
    speeds = np.array([0.02, 0.03, 0.05, 0.1, 0.3])
    f_t = np.array([whirl_friction(w)[0] for w in speeds])
    assert np.all(np.diff(f_t) < 0) and np.all(f_t > -0.2 * normal)
    np.testing.assert_allclose([whirl_friction(-w)[0] for w in speeds], -f_t, rtol=1e-12)


@pytest.mark.parametrize("whirl_speed", [4.0, 0.5, -4.0, -25.0])
def test_slip_friction_opposes_the_contact_point_slip_velocity(whirl_speed):
    p = params(friction_velocity="slip")
    ux, uy, vx, vy = friction_state(whirl_speed)
    r = math.hypot(ux, uy)
    slip = r * whirl_speed + CFG.stabilizer_radius * OMEGA_40_RPM
    normal = 1.0e8 * 1e-4
    fx, fy = contact_force(ux, uy, vx, vy, OMEGA_40_RPM, p)
    expected = -0.2 * normal * math.tanh(slip / CFG.friction_slip_scale)
    assert tangential(ux, uy, fx, fy) == pytest.approx(expected, rel=1e-9)
    # A slow backward whirl still slips forward (spin dominates): friction points backward.
    assert math.copysign(1.0, tangential(ux, uy, fx, fy)) == -math.copysign(1.0, slip)


# --- switches -------------------------------------------------------------------------------------
def test_switches_zero_their_forces():
    state = friction_state(2.0)
    assert forces.imbalance_force(0.3, OMEGA_40_RPM, params(imbalance=False)) == (0.0, 0.0)
    assert forces.drag_force(*state, params(drag=False)) == (0.0, 0.0)
    damper = (-300.0 * state[2], -300.0 * state[3])
    assert forces.stabilizer_force(*state, OMEGA_40_RPM, True, params(contact=False)) == pytest.approx(damper)
    ux, uy = state[:2]
    fx, fy = contact_force(*state, OMEGA_40_RPM, params(friction=False))
    assert tangential(ux, uy, fx, fy) == pytest.approx(0.0, abs=1e-9)
    assert radial(ux, uy, fx, fy) == pytest.approx(-1.0e4, rel=1e-9)
    assert params(contact=False)[forces.P_FRICTION] == 0.0      # no wall, no friction


# --- Jacobians vs central differences -------------------------------------------------------------
def central_difference(func, x, scales):
    """d func / d x (columns) by central differences with steps FD_RELATIVE_STEP * scales."""
    x = np.asarray(x, dtype=float)
    columns = []
    for j in range(x.size):
        h = FD_RELATIVE_STEP * scales[j]
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        columns.append((np.asarray(func(xp)) - np.asarray(func(xm))) / (2.0 * h))
    return np.column_stack(columns)


def assert_jacobian(analytic, numeric):
    scale = np.abs(numeric).max()
    if scale == 0.0:
        assert np.abs(analytic).max() == 0.0
        return
    assert np.abs(analytic - numeric).max() / scale < JACOBIAN_RTOL


def random_point_states(rng, count, in_contact, friction_velocity, omega):
    """Stabilizer states in contact (r > s0) or inside the clearance, whose friction argument
    (whirl speed or slip velocity) straddles the tanh scale (unsaturated) or lies far beyond it."""
    out = []
    for k in range(count):
        ratio = rng.uniform(1.001, 1.05) if in_contact else rng.uniform(0.2, 0.95)
        r, angle = ratio * CFG.clearance, rng.uniform(-math.pi, math.pi)
        spread = 2.0 if k % 2 == 0 else 200.0
        if friction_velocity == "whirl":
            whirl = rng.uniform(-spread, spread) * CFG.friction_whirl_scale
        else:
            slip = rng.uniform(-spread, spread) * CFG.friction_slip_scale
            whirl = (slip - CFG.stabilizer_radius * omega) / r
        out.append(friction_state(whirl, angle, r - CFG.clearance, rng.uniform(-0.1, 0.1)))
    return out


@pytest.mark.parametrize("drag_law", ["velocity_squared", "printed"])
def test_midspan_jacobian(drag_law):
    p = params(drag_law=drag_law)
    rng = np.random.default_rng(RNG_SEED)
    du, dv = np.zeros((2, 2)), np.zeros((2, 2))
    for _ in range(8):
        x = np.concatenate([rng.uniform(-0.08, 0.08, 2), rng.uniform(-0.5, 0.5, 2)])
        forces.midspan_jacobian(*x, p, du, dv)
        numeric = central_difference(lambda s: forces.midspan_force(*s, 0.3, OMEGA_40_RPM, p), x,
                                     [0.08, 0.08, 0.5, 0.5])
        assert_jacobian(du, numeric[:, :2])
        assert_jacobian(dv, numeric[:, 2:])


@pytest.mark.parametrize("friction_velocity", ["whirl", "slip"])
@pytest.mark.parametrize("in_contact", [True, False])
def test_stabilizer_jacobian(friction_velocity, in_contact):
    p = params(friction_velocity=friction_velocity)
    rng = np.random.default_rng(RNG_SEED)
    du, dv = np.zeros((2, 2)), np.zeros((2, 2))
    for x in random_point_states(rng, 10, in_contact, friction_velocity, OMEGA_40_RPM):
        forces.stabilizer_jacobian(*x, OMEGA_40_RPM, in_contact, p, du, dv)
        numeric = central_difference(lambda s: forces.stabilizer_force(*s, OMEGA_40_RPM, in_contact, p), x,
                                     [CFG.clearance, CFG.clearance, 0.1, 0.1])
        assert_jacobian(du, numeric[:, :2])
        assert_jacobian(dv, numeric[:, 2:])


def modal_state_near(system, rng, in_contact):
    """A modal state whose stabilizers sit just beyond (or well inside) the clearance."""
    n = system.n_modes
    y = rng.normal(size=n)
    u = system.stabilizer_maps[0] @ y
    target = (1.01 if in_contact else 0.5) * system.cfg.clearance
    y *= target / np.hypot(*u)
    return np.concatenate([y, rng.normal(scale=0.5, size=n), [rng.uniform(0, 2 * math.pi)]])


@pytest.mark.parametrize("friction_velocity", ["whirl", "slip"])
@pytest.mark.parametrize("drag_law", ["velocity_squared", "printed"])
@pytest.mark.parametrize("in_contact", [True, False])
def test_modal_jacobian_matches_finite_differences(friction_velocity, drag_law, in_contact):
    system = ModalSystem.from_config(CFG.replace(friction_velocity=friction_velocity, drag_law=drag_law))
    rng = np.random.default_rng(RNG_SEED)
    n = system.n_modes
    flags = np.array([1, 1] if in_contact else [0, 0], dtype=np.int64)
    for _ in range(3):
        z = modal_state_near(system, rng, in_contact)

        def rhs(x):
            out = np.zeros(system.state_size)
            modal_rhs(np.append(x, z[-1]), OMEGA_40_RPM, flags, system.arrays, out)
            return out[:2 * n]

        scales = np.maximum(np.abs(z[:2 * n]), 1.0)
        numeric = central_difference(rhs, z[:2 * n], scales)
        assert_jacobian(modal_jacobian(system, z, OMEGA_40_RPM, flags), numeric)
        # The contact part is there: the in-contact Jacobian differs from the free one.
        free = modal_jacobian(system, z, OMEGA_40_RPM, np.zeros(2, dtype=np.int64))
        assert (np.abs(free - numeric).max() > 1.0) == in_contact


# --- friction regularisation ----------------------------------------------------------------------
# In the steady 40-rpm whirl and even through the first impacts from rest the whirl speed at
# the wall is >= 15 tanh scales (tanh saturated): there the scale cannot matter.  It matters
# where the stabilizer meets the wall with almost no whirl: the collar moving towards the wall
# along x, offset ONSET_OFFSET_M along y, so the whirl speed at the first contact is
# offset * v / s0^2 ~ 0.8 q_s, and each rebound slows the whirl further.
ONSET_OFFSET_M = 2e-3
ONSET_SPEED_M_S = 0.05
ONSET_SPAN_S = 1.0
ONSET_CFG = CFG.replace(imbalance=False, drag=False, rtol=1e-8, atol=1e-11)
STABILIZERS = ("upper_stabilizer_displacement", "lower_stabilizer_displacement")


def onset_run(cfg):
    """The stabilizers' motion [m] and whirl speed [rad/s] over ONSET_SPAN_S from the onset state."""
    system = ModalSystem.from_config(cfg)
    n = system.n_modes
    kinds = [(m.kind, m.plane) for m in system.model.retained]
    tx, ty = kinds.index(("translation", "x2")), kinds.index(("translation", "x3"))
    z = system.initial_state()
    z[ty] = ONSET_OFFSET_M / system.stabilizer_maps[0][1, ty]
    z[n + tx] = ONSET_SPEED_M_S / abs(system.stabilizer_maps[0][0, tx])
    result = stepper.simulate(system, 40.0, duration_s=ONSET_SPAN_S, state=stepper.new_state(system, z),
                                 sampling="rate", sample_rate_hz=5000.0)
    u = result.points["upper_stabilizer_displacement"]
    v = result.points["upper_stabilizer_velocity"]
    whirl = (u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]) / np.maximum(np.hypot(u[:, 0], u[:, 1]), 1e-30) ** 2
    return result, whirl[result.contact_flags[:, 0] == 1]


def onset_deviation(a, b) -> float:
    return max(float(np.abs(a.points[k] - b.points[k]).max()) for k in STABILIZERS)


def test_response_converges_as_the_friction_regularisation_sharpens():
    """Regularised Coulomb friction: as the tanh scale q_s -> 0 the response converges (it does
    not keep changing), and q_s itself moves it by much less than friction does.

    Measured (stabilizer displacements, max over 1 s): friction on vs off 9.9e-4 m; q_s -> q_s/2
    7.4e-5 m, q_s/2 -> q_s/4 4.3e-5 m, q_s/4 -> q_s/8 2.4e-5 m (ratio ~0.58 per halving).
    """
    base, whirl = onset_run(ONSET_CFG)
    assert len(whirl) > 1000
    assert np.mean(np.abs(whirl) < CFG.friction_whirl_scale) > 0.5       # tanh not saturated
    off, _ = onset_run(ONSET_CFG.replace(friction=False))
    friction_effect = onset_deviation(base, off)
    assert friction_effect > 5e-4
    runs = [base] + [onset_run(ONSET_CFG.replace(friction_whirl_scale=CFG.friction_whirl_scale / d))[0]
                     for d in (2.0, 4.0, 8.0)]
    changes = [onset_deviation(a, b) for a, b in zip(runs, runs[1:])]
    assert changes[0] < 0.1 * friction_effect
    assert changes[1] < 0.75 * changes[0] and changes[2] < 0.75 * changes[1]
