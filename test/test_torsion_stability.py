"""Linear stability of steady rotation of the NL&C 2007 chain against simulation.

At steady rotation the bit sees the damping c_b + dT_b/dw, lowered by velocity weakening.
As the drive torque u falls the speed falls, the weakening steepens, and a complex pair of the
slipping Jacobian crosses the imaginary axis (a Hopf point) at u_c = 9263.05 N m, 0.3 % above
the fold u_fold = 9236.34 N m where steady rotation ceases to exist.  Simulation: the bit
sticks from a perturbed steady rotation below u_c and not above it (bisected onset within
0.5 %).  The stick-slip cycle is not born at u_c: it coexists with stable steady rotation from
about 9.9 kN m (below, the open-loop drive stalls with the bit stuck) up to about 10.55 kN m
(continuation upwards from the u = 10 kN m cycle) -- strongly subcritical, hysteretic.
"""
import dataclasses

import numpy as np
import pytest

from drillstring_sim.torsion.chain import STUCK, nlc_2007_chain
from drillstring_sim.torsion.hybrid import integrate, simulate
from drillstring_sim.torsion.stability import (stability_onset_torque, steady_eigenvalues, steady_speeds,
                                               steady_state)

CHAIN = nlc_2007_chain()
BIT_KICK_RAD_S = 1e-3


def at(u_nm):
    return dataclasses.replace(CHAIN, drive_torque_nm=u_nm)


@pytest.fixture(scope="module")
def onset():
    return stability_onset_torque(CHAIN, 9240.0, 9400.0)


def test_steady_rotation_balances_every_torque():
    chain = at(11_000.0)
    (slow, fast) = steady_speeds(chain)  # the balance u(Omega) falls, then rises: two speeds
    assert 0.0 < slow < fast
    for omega in (slow, fast):
        x = steady_state(chain, omega)
        np.testing.assert_allclose(chain.rhs(x, 1), 0.0, atol=1e-9)
    assert len(steady_speeds(at(9000.0))) == 0  # below the fold no steady rotation exists


def test_onset_is_a_hopf_point_just_above_the_fold(onset):
    assert onset == pytest.approx(9263.05, abs=0.05)
    lead = steady_eigenvalues(at(onset))[0]
    assert abs(lead.real) < 1e-6
    assert abs(lead.imag) == pytest.approx(0.995, abs=0.005)  # rad/s: the second torsional mode
    omegas = np.linspace(2.0, 3.0, 2001)
    balance = (CHAIN.table_damping_nms_per_rad + CHAIN.bit_damping_nms_per_rad) * omegas + np.array(
        [CHAIN.bit.slip_torque(w) for w in omegas])
    assert balance.min() == pytest.approx(9236.34, abs=0.05)
    assert onset > balance.min()


def test_simulated_decay_rate_matches_the_leading_eigenvalue(onset):
    """5 % above onset a small kick on the bit decays at Re(lambda_1) (peaks of |w_b - Omega|)."""
    chain = at(1.05 * onset)
    omega = steady_speeds(chain)[-1]
    x0 = steady_state(chain, omega)
    x0[chain.bit_index] += BIT_KICK_RAD_S
    tr = simulate(chain, x0, 120.0, sample_dt_s=0.01)
    dev = np.abs(tr.x[:, chain.bit_index] - omega)
    peaks = [i for i in range(1, len(dev) - 1) if dev[i] >= dev[i - 1] and dev[i] > dev[i + 1] and tr.t[i] > 30.0]
    rate = np.polyfit(tr.t[peaks], np.log(dev[peaks]), 1)[0]
    assert rate == pytest.approx(steady_eigenvalues(chain)[0].real, rel=0.05)


def _bit_sticks_from_steady_rotation(u_nm, fallback_state, duration_s=300.0):
    chain = at(u_nm)
    speeds = steady_speeds(chain)
    x0 = steady_state(chain, speeds[-1]) if len(speeds) else fallback_state.copy()
    x0[chain.bit_index] += BIT_KICK_RAD_S
    switches = integrate(chain, 0.0, x0, duration_s, rtol=1e-8, atol=1e-10)[3]
    return any(s.after == STUCK for s in switches)


def test_simulated_loss_of_steady_rotation_matches_the_prediction(onset):
    """Bisection on u of "a kicked steady rotation sticks within 300 s", from [0.98, 1.02] u_c.
    Below the fold (0.9971 u_c) there is no steady rotation; the run starts from that at u_c."""
    x_onset = steady_state(at(onset), steady_speeds(at(onset))[-1])
    lo, hi = 0.98 * onset, 1.02 * onset
    assert _bit_sticks_from_steady_rotation(lo, x_onset) and not _bit_sticks_from_steady_rotation(hi, x_onset)
    for _ in range(4):  # bracket 0.25 % wide
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _bit_sticks_from_steady_rotation(mid, x_onset) else (lo, mid)
    assert 0.5 * (lo + hi) == pytest.approx(onset, rel=0.005)


@pytest.mark.slow
def test_stick_slip_branch_coexists_with_stable_steady_rotation():
    """Both branches at u = 10.4 kN m (12 % above u_c): a kicked steady rotation stays steady,
    while the stick-slip cycle continued upwards from u = 10 kN m persists; by 10.7 kN m the
    continued cycle has jumped to steady rotation."""
    x = integrate(CHAIN, 0.0, np.zeros(CHAIN.dim), 200.0, rtol=1e-8, atol=1e-10)[1]
    sticking = {}
    for u in (10_100.0, 10_200.0, 10_300.0, 10_400.0, 10_500.0, 10_600.0, 10_700.0):
        t, x, _, switches = integrate(at(u), 0.0, x, 200.0, rtol=1e-8, atol=1e-10)
        sticking[u] = sum(1 for s in switches if s.after == STUCK and s.t > 100.0)
    assert sticking[10_400.0] >= 10  # about 12 cycles of 8.3 s in 100 s
    assert sticking[10_700.0] == 0
    assert steady_eigenvalues(at(10_400.0))[0].real < 0.0
    assert not _bit_sticks_from_steady_rotation(10_400.0, None, duration_s=200.0)
