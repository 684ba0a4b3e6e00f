"""The coupled lateral-torsional kernel (drillstring_sim.integration.coupled_kernel, issue 20).

* Coupling off: the torsional half reproduces the torsional kernel (an RK4 integrator of its
  own) at the field preset -- stick times and bit peak within 1e-6 (measured about 1e-10;
  with the inertia top too, slow) -- and the lateral half the thesis kernel within 1e-7 over
  6 revolutions at 45 rpm (measured 9.4e-10; the horizon keeps tolerance times growth far
  below the bound);
* the wall-friction power: what the friction takes from the lateral modes and the torsional
  modes, plus the kinematic top's share Omega M, equals the closed form
  -mu F_n tanh(slip / scale) slip from the stabilizers' kinematics, sample by sample and over
  a run (the coupling's sign), and it is dissipative;
* at the field preset, 150 kN and 30 rpm: the bit sticks and slips, and the collar's lateral
  speed follows the local spin (small while the bit is stuck, large in the slip phase) where
  the uncoupled model's does not;
* the tangent vectors (central differences of the field, saltation at the bit) against
  finite differences of the state-only flow over a horizon with stick and contact switches.
"""
import numpy as np
import pytest
from scipy.integrate import trapezoid          # numpy 1.26 (Ubuntu 24.04) has no np.trapezoid

from drillstring_sim.dynamics import forces
from drillstring_sim.dynamics.coupled_system import STUCK, CoupledSystem
from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.integration import stepper
from drillstring_sim.integration.coupled_kernel import EVENT_BIT, CoupledKernel
from drillstring_sim.integration.torsional_kernel import STUCK as TORSION_STUCK
from drillstring_sim.integration.torsional_kernel import TorsionalKernel
from drillstring_sim.model.config import ModelConfig
from drillstring_sim.model.presets import field_string
from drillstring_sim.torsion.system import rpm_to_rad_s

TIGHT = dict(rtol=1e-11, atol=1e-13)


def _sticks(run):
    return run.event_t[(run.event_kind == EVENT_BIT) & (run.event_after == STUCK)]


@pytest.mark.parametrize("top_drive", ["kinematic", pytest.param("inertia", marks=pytest.mark.slow)])
def test_uncoupled_torsion_reproduces_the_torsional_kernel(top_drive):
    """Field preset at 60 rpm, no imbalance (the collar stays on the axis: no contact, no wall
    moment), coupling off: from the untwisted string with the bit at rest, 70 s (8 sticks);
    with the top drive's inertia and PI loop as well (measured 3.7e-11 apart)."""
    cfg = field_string(friction_velocity="slip", imbalance=False, top_drive=top_drive)
    system = CoupledSystem.from_config(cfg, 60.0, spin_coupling=False, moment_coupling=False)
    kernel = CoupledKernel(system)
    reference = TorsionalKernel(system.torsion, step_fraction=0.002)
    n_steps, dt = reference.grid(70.0)
    ref = reference.run(system.initial_state()[system.torsion_slice], 70.0)
    run = kernel.run(system.initial_state(), 70.0, control=kernel.control._replace(**TIGHT), sample_dt_s=dt)
    assert np.all(run.z[:, :2 * system.n_modes] == 0.0)
    ref_sticks = ref.event_t[ref.event_after == TORSION_STUCK]
    assert len(ref_sticks) == len(_sticks(run)) >= 7
    np.testing.assert_allclose(_sticks(run), ref_sticks, rtol=1e-6)
    assert np.diff(_sticks(run))[-1] == pytest.approx(np.diff(ref_sticks)[-1], rel=1e-6)
    late = ref.t > 35.0
    peak = system.bit_speed(run.z[1:])[late].max()
    assert peak == pytest.approx((ref.x[late] @ system.torsion.h + system.torsion.h0).max(), rel=1e-6)
    assert peak > 3.0 * rpm_to_rad_s(60.0)        # the slip phase's overshoot of the set speed


def test_uncoupled_lateral_half_reproduces_the_thesis_kernel():
    """The thesis collar (slip-velocity friction) at 45 rpm with 3 torsional modes beside it,
    coupling off: the lateral coordinates against the thesis kernel at the same tolerance over
    6 revolutions (8 s, 42 contact changes).  The two take different steps, so they differ by the
    tolerance grown over the horizon: 1e-10 e^{lambda 8 s} stays below 1e-7 for lambda < 0.8/s."""
    cfg = ModelConfig().replace(friction_velocity="slip", torsional_modes=3, rtol=1e-10, atol=1e-13)
    system = CoupledSystem.from_config(cfg, 45.0, spin_coupling=False, moment_coupling=False)
    run = CoupledKernel(system).run(system.initial_state(), 8.0, sample_dt_s=0.01)
    thesis = stepper.simulate(ModalSystem.from_config(cfg.replace(torsional_modes=0)), 45.0, duration_s=8.0,
                              sampling="rate", sample_rate_hz=100.0)
    n = system.n_modes
    assert run.stats["contact_events"] == thesis.stats["contact_events"] > 10
    lateral, ref = run.z[:, :2 * n], thesis.states[:, :2 * n]
    assert np.abs(lateral - ref).max() < 1e-7 * np.abs(ref).max()
    np.testing.assert_allclose(run.z[:, -1], thesis.states[:, -1], rtol=1e-12)


def _friction_pair(system):
    """The field of ``system`` without the imbalance, with and without the friction."""
    cfg = system.cfg.replace(imbalance=False)
    return (CoupledSystem.from_config(cfg, system.rpm),
            CoupledSystem.from_config(cfg.replace(friction_coefficient=0.0), system.rpm))


def _friction_power(system, pair, z, flags):
    """(modal power of the friction, closed form) [W] at state z: the friction's share of the
    lateral and torsional accelerations dotted with the modal velocities, plus Omega M (the
    kinematic top's share); and -sum_s mu F_n tanh(slip / scale) slip over the stabilizers.
    The share is the field with friction less the field without, both without the imbalance
    (whose phi_ddot term would carry the moment's effect on the torsion back into the lateral rows)."""
    with_friction, frictionless = pair
    n, tor = system.n_modes, system.torsion_slice
    delta = with_friction.rhs(z, flags, 1) - frictionless.rhs(z, flags, 1)
    modal = z[n:2 * n] @ delta[n:2 * n] + z[tor] @ delta[tor]
    moments = system.wall_moments(z, flags)
    modal += system.arrays.pt[0] * moments.sum()
    p, spins = system.arrays.p, system.local_speeds(z)
    closed = 0.0
    for s in range(2):
        (ux, uy), (vx, vy) = system.arrays.maps[s + 1] @ z[:n], system.arrays.maps[s + 1] @ z[n:2 * n]
        r = np.hypot(ux, uy)
        if flags[s] == 1:
            slip = (ux * vy - uy * vx) / r + p[forces.P_STAB_RADIUS] * spins[s + 1]
            normal = p[forces.P_WELL_STIFFNESS] * (r - p[forces.P_CLEARANCE])
            closed -= p[forces.P_FRICTION] * normal * np.tanh(slip / p[forces.P_FRICTION_SCALE]) * slip
    return modal, closed, moments


def test_wall_friction_power_is_the_closed_form_and_dissipates():
    """Field preset at 60 rpm from start-up, 20 s sampled every 40 ms (bit slipping, both
    stabilizers in contact most of the time): sample by sample and integrated over the run."""
    system = CoupledSystem.from_config(field_string(friction_velocity="slip"), 60.0)
    pair = _friction_pair(system)
    run = CoupledKernel(system).run(system.initial_state(), 20.0, sample_dt_s=0.04)
    slipping = run.flags[:, 2] != STUCK
    modal, closed, torsion_work = [], [], []
    for z, flags in zip(run.z[slipping], run.flags[slipping]):
        m, c, moments = _friction_power(system, pair, z, flags)
        modal.append(m)
        closed.append(c)
        torsion_work.append(moments @ system.local_speeds(z)[1:3])
    modal, closed = np.array(modal), np.array(closed)
    assert np.count_nonzero(closed) > 100
    np.testing.assert_allclose(modal, closed, rtol=1e-9, atol=1e-9 * np.abs(closed).max())
    assert np.all(closed <= 0.0)
    work = trapezoid(closed, run.t[slipping])
    assert trapezoid(modal, run.t[slipping]) == pytest.approx(work, rel=1e-9)
    assert work < -1e4                                         # J over the run
    # The moment works against the spin: the collar turns forward faster than it whirls.
    assert trapezoid(torsion_work, run.t[slipping]) < 0.0


@pytest.mark.chaotic
def test_stick_slip_phase_drives_the_lateral_motion():
    """150 kN at 30 rpm, from start-up (string untwisted, bit at rest), 3 starts 1e-9 apart: the
    bit still sticks and slips 30-80 s later (the motion is chaotic there, so only that is
    asserted of it).  Over the start-up (within 16 s, where the three starts agree), the collar
    follows the local spin: while the bit is stuck (to 12.4 s) the collar barely turns and its
    lateral speed is below 1e-3 of the slip phase's that follows (measured 6e-6 against 0.043
    m/s), and the speed correlates with phi_dot^2 at midspan (0.81; the imbalance is
    m e phi_dot^2).  Coupling off, the collar whirls at the imposed speed through the stick
    (0.0096 m/s) and the correlation vanishes (-0.12)."""
    cfg = field_string(friction_velocity="slip")
    for coupled in (True, False):
        system = CoupledSystem.from_config(cfg, 30.0, spin_coupling=coupled, moment_coupling=coupled)
        kernel, n = CoupledKernel(system), system.n_modes
        for kick in (0.0, 1e-9, -1e-9):
            z0 = system.initial_state()
            z0[0] += kick
            run = kernel.run(z0, 80.0, sample_dt_s=0.01)
            assert len(_sticks(run)[_sticks(run) > 30.0]) >= 3
            bit = run.event_t[run.event_kind == EVENT_BIT]
            assert run.event_after[run.event_kind == EVENT_BIT][0] == 1
            assert bit[0] == pytest.approx(12.37, abs=0.01)
            speed = np.hypot(*(run.z[:, n:2 * n] @ system.arrays.maps[0].T).T)
            spin = system.local_speeds(run.z)[:, 0]
            stuck, slipping = run.t < bit[0], (run.t > bit[0]) & (run.t < bit[1])
            start = run.t < bit[1]
            correlation = np.corrcoef(spin[start] ** 2, speed[start])[0, 1]
            if coupled:
                assert speed[stuck].mean() < 1e-3 * speed[slipping].mean()
                assert correlation > 0.6
            else:
                assert speed[stuck].mean() > 0.5 * speed[slipping].mean()
                assert abs(correlation) < 0.3


def test_tangent_vectors_match_finite_differences_of_the_flow_through_switches():
    """Field preset at 30 rpm, 150 kN, 1 s from 15.4 s after start-up (the end of the first slip
    phase: 19 contact changes and the bit sticking): the tangent integration (central
    differences of the compiled field: every cross block; the saltation at the stick) against
    central differences of the state-only flow map along 3 directions mixing lateral and
    torsional coordinates, within 1e-6 of the largest entry (measured 1.3e-7 along one).
    The contact hysteresis is tightened with the tolerance (gap_tol = rtol s0): a contact
    change located gap_tol past the surface misses a jump of order k_b gap_tol / gap rate in
    the tangent vectors (with the thesis's gap_tol 2e-5 s0, 5e-3 of them over 5 changes)."""
    system = CoupledSystem.from_config(field_string(friction_velocity="slip"), 30.0)
    kernel = CoupledKernel(system)
    control = kernel.control._replace(rtol=1e-10, atol=1e-12, gap_tol=1e-10 * system.cfg.clearance)
    z0 = kernel.run(system.initial_state(), 15.4).z_end
    rng = np.random.default_rng(20)
    m = system.tangent_size
    Q0 = rng.standard_normal((m, 3))
    Q0 /= np.linalg.norm(Q0, axis=0)
    horizon = 1.0
    run = kernel.run(z0, horizon, Q0, control=control)
    assert run.stats["bit_events"] == 1 and run.stats["contact_events"] >= 10
    assert run.flags_end[2] == STUCK
    flags0 = kernel.initial_flags(z0)
    for j in range(3):
        step = 1e-8 * np.abs(z0[:m]).max()
        ends = []
        for sign in (1.0, -1.0):
            z = z0.copy()
            z[:m] += sign * step * Q0[:, j]
            ends.append(kernel.run(z, horizon, control=control, flags=flags0).z_end[:m])
        fd = (ends[0] - ends[1]) / (2.0 * step)
        np.testing.assert_allclose(run.Q_end[:, j], fd, atol=1e-6 * np.abs(fd).max())


@pytest.mark.slow
def test_lyapunov_exponents_of_the_coupled_stick_slip_cycle():
    """The field preset's stick-slip cycle at 60 rpm, 150 kN, without the imbalance (the collar
    stays on the axis, so the cycle is periodic) through the coupled kernel and its saltations,
    3 starts: lambda_1's interval contains 0 (the direction along the cycle), and lambda_2 and
    lambda_3 that of the collar's slowest lateral mode pair, -(2 zeta omega)_1 / 2 = -5.5e-5 1/s
    (the lateral modes of the 2 km string are very lightly damped; the torsion's second Floquet
    exponent, -0.24 1/s, lies far below)."""
    from drillstring_analysis.chaos.lyapunov import lyapunov_spectrum
    from drillstring_analysis.drillstring.coupled_flow import CoupledTangentFlow

    system = CoupledSystem.from_config(field_string(friction_velocity="slip", imbalance=False), 60.0)
    flow = CoupledTangentFlow(CoupledKernel(system))
    tor = system.torsion_slice
    for kick in (0.0, 1e-3, -1e-3):
        z0 = system.initial_state()
        z0[tor.start] += kick
        res = lyapunov_spectrum(flow, z0, settle_time=300.0, n_intervals=100, interval=2.0, k=3,
                                align_intervals=64)
        assert res.ci_low[0] <= 0.0 <= res.ci_high[0]
        lateral = -0.5 * system.arrays.damping.min()
        for i in (1, 2):
            assert res.ci_low[i] <= lateral <= res.ci_high[i]
    assert flow.switch_count > 0
