"""The compiled torsional kernel (drillstring_sim.integration.torsional_kernel) against the
Python event-driven integrator (torsion.hybrid) and the linear stability analysis.

* NL&C 2007 chain: stick-slip period and bit peak within 0.5 % of hybrid's (measured 5e-6 and
  3e-5 apart at the converged cycle); the monodromy matrix through the kernel's saltation
  matrices over one period has hybrid's Floquet multipliers (1, 0.7631, ..., 0);
* Lyapunov exponents of the cycle from the kernel (QR every 2 s, 3 initial conditions):
  lambda_1's interval contains 0, lambda_2's contains hybrid's Floquet exponent ln|mu_2| / T;
* field preset at 60 rpm: the simulated loss of steady rotation in weight on bit (a kicked
  steady rotation grows or decays) within 0.5 % of the Hopf point of the slipping Jacobian
  (116.09 kN), and the decay rate of the kick equal to the leading real part;
* field preset in stick-slip: the monodromy matrix through the modal saltations equals the
  finite-difference flow map; the PI top drive reaches a new set point; start-up falls into
  stick-slip far below the Hopf point (the subcritical branch).
"""
import numpy as np
import pytest

from drillstring_sim.integration.torsional_kernel import STUCK, TorsionalKernel
from drillstring_sim.model.presets import field_string
from drillstring_sim.torsion.chain import nlc_2007_chain
from drillstring_sim.torsion.hybrid import integrate, simulate, stick_slip_cycle
from drillstring_sim.torsion.system import from_chain, from_config, rpm_to_rad_s

from drillstring_analysis.chaos.lyapunov import lyapunov_spectrum
from drillstring_analysis.drillstring.torsion_flow import KernelTangentFlow

CHAIN = nlc_2007_chain()
B = CHAIN.bit_index
KERNEL = TorsionalKernel(from_chain(CHAIN))
SETTLE_S = 300.0  # 36 periods: the second multiplier 0.763 leaves 6e-5 of the start


@pytest.fixture(scope="module")
def cycle():
    return stick_slip_cycle(CHAIN, np.zeros(CHAIN.dim), SETTLE_S)


def test_chain_period_and_bit_peak_match_the_python_integrator(cycle):
    run = KERNEL.run(np.zeros(CHAIN.dim), SETTLE_S + 5 * cycle.period_s)
    sticks = run.event_t[run.event_after == STUCK]
    assert np.all(np.isin(run.event_after, (STUCK, 1)))  # stick and forward break-away only
    period = np.diff(sticks)[-1]
    assert period == pytest.approx(cycle.period_s, rel=5e-3)
    reference = simulate(CHAIN, cycle.x0, cycle.period_s, sample_dt_s=0.001).x[:, B].max()
    assert reference == pytest.approx(6.7, rel=0.05)  # the NL&C figure's bit peak
    assert run.x[run.t > SETTLE_S, B].max() == pytest.approx(reference, rel=5e-3)


def test_monodromy_through_the_kernel_saltations_has_the_floquet_multipliers(cycle):
    x0 = integrate(CHAIN, 0.0, cycle.x0, 1.0)[1]  # one second into the stick phase
    run = KERNEL.run(x0, cycle.period_s, np.eye(CHAIN.dim))
    assert list(run.event_after) == [1, STUCK]
    mu = np.linalg.eigvals(run.Q_end)
    mu = mu[np.argsort(-np.abs(mu))]
    np.testing.assert_allclose(np.abs(mu[:2]), np.abs(cycle.multipliers[:2]), atol=3e-3)
    assert abs(mu[-1]) < 1e-10  # the stick projection


@pytest.mark.slow
def test_kernel_lyapunov_exponents_of_the_cycle(cycle):
    floquet = cycle.floquet_exponents
    flow = KernelTangentFlow(KERNEL)
    starts = [np.zeros(CHAIN.dim), np.eye(CHAIN.dim)[0] * 2.0, np.eye(CHAIN.dim)[-1] * 5.0]
    for x0 in starts:
        res = lyapunov_spectrum(flow, x0, settle_time=SETTLE_S, n_intervals=100, interval=2.0, k=3,
                                align_intervals=64)
        assert res.ci_low[0] <= 0.0 <= res.ci_high[0]
        assert res.ci_high[1] < 0.0
        assert res.ci_low[1] <= floquet[1] <= res.ci_high[1]


PRESET = field_string()
OMEGA = rpm_to_rad_s(60.0)
KICK_RAD_S = 1e-3
#: A sampling stride no run reaches: the final state only.
NO_SAMPLES = 10 ** 12


def _kicked_run(wob_n, duration_s=600.0):
    """Deviation of the bit speed [rad/s] from steady rotation after a kick along the bit's
    modal participation, sampled every 10 steps."""
    system = from_config(PRESET.replace(wob_n=wob_n), 60.0)
    x0 = system.steady_state(OMEGA) + KICK_RAD_S * system.h
    run = TorsionalKernel(system).run(x0, duration_s, sample_every=10)
    assert run.n_events == 0
    return run.t, run.x @ system.h + system.h0 - OMEGA, system


def _grows(wob_n):
    """Whether the kicked deviation's envelope grows, the last third of the run against the
    middle third (the first holds the decaying higher modes the kick also excites)."""
    _, dev, _ = _kicked_run(wob_n)
    third = len(dev) // 3
    return np.abs(dev[-third:]).max() > np.abs(dev[third:2 * third]).max()


@pytest.fixture(scope="module")
def hopf_wob():
    return from_config(PRESET, 60.0).hopf_wob(OMEGA, 1e3, 1e6)


def test_preset_hopf_point_at_60_rpm(hopf_wob):
    assert hopf_wob == pytest.approx(116_088.0, rel=1e-4)
    assert PRESET.wob_n > hopf_wob  # the preset itself is beyond the onset


@pytest.mark.slow
def test_simulated_onset_in_wob_matches_the_hopf_point(hopf_wob):
    stable, unstable = 0.98 * hopf_wob, 1.02 * hopf_wob
    assert not _grows(stable) and _grows(unstable)
    for _ in range(4):
        mid = 0.5 * (stable + unstable)
        stable, unstable = (stable, mid) if _grows(mid) else (mid, unstable)
    assert 0.5 * (stable + unstable) == pytest.approx(hopf_wob, rel=5e-3)


def test_decay_of_a_kick_is_the_leading_real_part(hopf_wob):
    t, dev, system = _kicked_run(0.5 * hopf_wob, duration_s=300.0)
    peaks = [i for i in range(1, len(dev) - 1) if dev[i] >= dev[i - 1] and dev[i] > dev[i + 1]]
    rate = np.polyfit(t[peaks], np.log(dev[peaks]), 1)[0]
    assert rate == pytest.approx(system.steady_eigenvalues(OMEGA)[0].real, rel=0.02)


@pytest.mark.slow
def test_pi_top_drive_brings_the_string_to_a_new_set_speed():
    """Inertia top drive (default PI loop; Hopf point 176.6 kN at 60 rpm) at 100 kN, turning
    steadily at 50 rpm when the set point steps to 60 rpm: the integral action removes the
    speed error, so the string ends in the steady rotation at 60 rpm (bit slipping throughout)."""
    cfg = PRESET.replace(top_drive="inertia", wob_n=100_000.0)
    system = from_config(cfg, 60.0)
    x0 = from_config(cfg, 50.0).steady_state(rpm_to_rad_s(50.0))
    run = TorsionalKernel(system).run(x0, 1500.0, sample_every=100)
    assert run.n_events == 0
    target = system.steady_state(OMEGA)
    assert system.bit_speed(run.x_end) == pytest.approx(OMEGA, rel=1e-4)
    np.testing.assert_allclose(run.x_end, target, atol=1e-4 * np.abs(target).max())


def test_start_up_falls_into_stick_slip_far_below_the_hopf_point(hopf_wob):
    """The other branch: from an untwisted string with the bit at rest and the top at 60 rpm,
    stick-slip persists at 20 kN, a sixth of the Hopf point -- the bit released from rest swings
    to about twice the set speed and back to 0 (lightly damped string): strongly subcritical."""
    system = from_config(PRESET.replace(wob_n=20_000.0), 60.0)
    x0 = -system.h * system.h0 / float(system.h @ system.h)
    run = TorsionalKernel(system).run(x0, 600.0, sample_every=10)
    late = run.t > 300.0
    assert np.sum(run.event_after[run.event_t > 300.0] == STUCK) >= 30
    assert (run.x[late] @ system.h + system.h0).max() == pytest.approx(2.1 * OMEGA, rel=0.1)


def test_preset_monodromy_through_the_saltations_equals_the_finite_difference_flow_map():
    """The field preset's stick-slip cycle at 60 rpm (150 kN; period 8.188 s after 600 s from
    start-up): over one period from 1 s after a break-away, the tangent integration through
    the modal saltations (stick entry projects onto w_b = psi_b . v + Omega = 0, a plane
    oblique to every coordinate) equals the central-difference Jacobian of the state-only
    flow map on the same grid (measured 1.7e-6 apart, relative); multipliers 1 (along the
    flow), 0.143, ..., 0 (the stick projection)."""
    system = from_config(PRESET, 60.0)
    kernel = TorsionalKernel(system)
    x_start = -system.h * system.h0 / float(system.h @ system.h)
    settled = kernel.run(x_start, 600.0, sample_every=NO_SAMPLES)
    breakaways = settled.event_t[settled.event_after == 1]
    period = np.diff(breakaways)[-1]
    assert period == pytest.approx(np.diff(breakaways)[-2], rel=1e-6)  # converged cycle
    x0 = kernel.run(x_start, breakaways[-3] + 1.0, sample_every=NO_SAMPLES).x_end
    M = kernel.run(x0, period, np.eye(system.dim), sample_every=NO_SAMPLES).Q_end
    columns = []
    for j in range(system.dim):
        step = 1e-6 * max(1.0, abs(x0[j]))
        ends = [kernel.run(x0 + sign * step * np.eye(system.dim)[j], period,
                           sample_every=NO_SAMPLES).x_end for sign in (1.0, -1.0)]
        columns.append((ends[0] - ends[1]) / (2.0 * step))
    np.testing.assert_allclose(M, np.column_stack(columns), atol=2e-5 * np.abs(M).max())
    mu = np.sort(np.abs(np.linalg.eigvals(M)))[::-1]
    assert mu[0] == pytest.approx(1.0, abs=1e-4)
    assert mu[1] == pytest.approx(0.1434, abs=1e-3)
    assert mu[-1] < 1e-10
