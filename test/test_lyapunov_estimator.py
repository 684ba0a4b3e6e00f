"""Tests of drillstring_analysis.chaos.lyapunov against closed forms and known values."""
from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring_analysis.chaos.lyapunov import (MIN_CI_INTERVALS, LyapunovAccumulator, OdeTangentFlow,
                                                 StoppingRule, StreamingLyapunov, growth_variance,
                                                 lyapunov_spectrum, lyapunov_verdict, substep_count)
from drillstring_analysis.chaos.reference_systems import (LORENZ_EXPONENTS, LORENZ_PARAMETERS, LorenzFlow,
                                                          lorenz_jacobian, lorenz_rhs)

from orbits import N_STARTS, PERTURBATION

# Lorenz system, classical parameters.
SIGMA, RHO, BETA = LORENZ_PARAMETERS
#: Published Lorenz spectrum (Sprott, "Chaos and Time-Series Analysis", 2003) [1/s].
LORENZ_L1, _, LORENZ_L3 = LORENZ_EXPONENTS
#: Divergence of the Lorenz vector field (constant): the exact sum of its exponents [1/s].
LORENZ_TRACE = -(SIGMA + 1.0 + BETA)
LORENZ_X0 = np.array([1.0, 1.0, 1.0])
LORENZ_STEP = 0.01          # s, RK4 step
LORENZ_SETTLE = 50.0        # s, onto the attractor
LORENZ_INTERVAL = 0.5       # s, renormalisation interval


def lorenz_flow(max_step=LORENZ_STEP):
    return OdeTangentFlow(lorenz_rhs, lorenz_jacobian, dim=3, max_step=max_step)


@pytest.fixture(scope="module")
def lorenz_full_spectrum():
    return lyapunov_spectrum(lorenz_flow(), LORENZ_X0, settle_time=LORENZ_SETTLE,
                             n_intervals=2000, interval=LORENZ_INTERVAL, k=3)


@pytest.mark.slow
def test_lorenz_full_spectrum_matches_published_values(lorenz_full_spectrum):
    l1, l2, l3 = lorenz_full_spectrum.exponents
    assert l1 == pytest.approx(LORENZ_L1, abs=0.02)
    assert abs(l2) < 0.02
    assert l3 == pytest.approx(LORENZ_L3, abs=0.1)


@pytest.mark.slow
def test_lorenz_exponent_sum_equals_divergence(lorenz_full_spectrum):
    # Sum of all exponents = time average of tr J, which is constant for Lorenz.
    assert lorenz_full_spectrum.exponents.sum() == pytest.approx(LORENZ_TRACE, abs=0.02)
    # Holds along the whole run, not just at the end (RK4 error ~1e-4 at h = 0.01 s).
    np.testing.assert_allclose(lorenz_full_spectrum.history.sum(axis=1), LORENZ_TRACE,
                               atol=1e-3)


@pytest.mark.slow
def test_lorenz_orthonormality_and_bookkeeping(lorenz_full_spectrum):
    res = lorenz_full_spectrum
    assert res.orthonormality_error.shape == (2000,)
    assert res.history.shape == (2000, 3)
    assert res.history_t[0] == pytest.approx(LORENZ_SETTLE + LORENZ_INTERVAL)
    assert res.final_time == pytest.approx(LORENZ_SETTLE + 2000 * LORENZ_INTERVAL)
    np.testing.assert_array_equal(res.history[-1], res.exponents)
    assert res.converged and res.convergence < 0.05


def test_damped_oscillator_exponents_are_minus_zeta_omega():
    omega, zeta = 1.0, 0.2                       # rad/s, -
    A = np.array([[0.0, 1.0], [-omega ** 2, -2.0 * zeta * omega]])
    flow = OdeTangentFlow(lambda t, x: A @ x, lambda t, x: A, dim=2, max_step=0.05)
    res = lyapunov_spectrum(flow, [1.0, 0.0], n_intervals=2000, interval=1.0, k=2)
    expected = -zeta * omega
    np.testing.assert_allclose(res.exponents, [expected, expected], rtol=1e-3)
    # tr A = -2 zeta omega exactly; only the RK4 truncation error (~(h w)^4/120) remains.
    assert res.exponents.sum() == pytest.approx(2.0 * expected, rel=1e-6)


def test_undamped_oscillator_finite_time_exponent_matches_closed_form():
    omega, duration = 2.0, 400.0                   # rad/s, s
    A = np.array([[0.0, 1.0], [-omega ** 2, 0.0]])
    flow = OdeTangentFlow(lambda t, x: A @ x, lambda t, x: A, dim=2, max_step=0.02)
    res = lyapunov_spectrum(flow, [1.0, 0.0], n_intervals=400, interval=1.0, k=1)
    # eta(t) = (cos wt, -w sin wt) from eta(0) = e1; with k = 1 renormalising only rescales,
    # so lambda(T) = ln|eta(T)| / T exactly -> 0 like 1/T (lambda_max = 0 for a centre).
    exact = math.log(math.hypot(math.cos(omega * duration),
                                omega * math.sin(omega * duration))) / duration
    assert res.exponents[0] == pytest.approx(exact, rel=1e-4)
    assert abs(exact) > 1e-4                       # the check is not vacuous


def test_extra_state_entries_are_integrated_but_not_perturbed():
    # Forced oscillator with the forcing phase carried as a third state entry.
    omega, zeta, Omega = 1.0, 0.1, 1.3
    def rhs(t, x):
        return np.array([x[1], -omega ** 2 * x[0] - 2 * zeta * omega * x[1] + np.cos(x[2]),
                         Omega])
    jac = lambda t, x: np.array([[0.0, 1.0], [-omega ** 2, -2 * zeta * omega]])
    flow = OdeTangentFlow(rhs, jac, dim=2, max_step=0.05)
    res = lyapunov_spectrum(flow, [0.0, 0.0, 0.0], n_intervals=50, interval=2.0, k=2)
    assert res.final_state[2] == pytest.approx(Omega * 100.0, rel=1e-12)
    assert res.exponents.sum() == pytest.approx(-2 * zeta * omega, rel=1e-6)


def test_configuration_errors_raise():
    with pytest.raises(ValueError):
        lyapunov_spectrum(lorenz_flow(), LORENZ_X0, n_intervals=1, k=4)
    with pytest.raises(ValueError):
        lyapunov_spectrum(lorenz_flow(), LORENZ_X0, n_intervals=1, k=2, Q0=np.eye(3))
    with pytest.raises(ValueError):
        StreamingLyapunov(lorenz_flow(), interval=0.0)


def test_given_q0_is_orthonormalised_not_accumulated():
    # Normal linear flow -0.3 I + rotation: every vector shrinks like exp(-0.3 t) exactly.
    A = np.array([[-0.3, 1.0], [-1.0, -0.3]])
    flow = OdeTangentFlow(lambda t, x: A @ x, lambda t, x: A, dim=2, max_step=0.05)
    res = lyapunov_spectrum(flow, [1.0, 0.0], n_intervals=20, interval=1.0, k=2,
                            Q0=np.array([[5.0, 1.0], [0.0, 1.0]]))
    np.testing.assert_allclose(res.exponents, [-0.3, -0.3], rtol=1e-6)


def test_substep_count_ignores_round_off():
    assert substep_count(0.3 - 0.2, 0.1) == 1      # 0.09999999999999998
    assert substep_count(0.1 + 0.2, 0.1) == 3      # 0.30000000000000004
    assert substep_count(0.25, 0.1) == 3


def test_accumulator_qr_has_positive_diagonal_and_sums_logs():
    acc = LyapunovAccumulator(k=2, t0=0.0)
    Y = np.array([[-2.0, 0.0], [0.0, 3.0], [0.0, 0.0]])
    Q = acc.renormalise(0.5, Y)
    np.testing.assert_allclose(Q, [[-1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    np.testing.assert_allclose(acc.exponents, np.log([2.0, 3.0]) / 0.5)
    assert acc.convergence() == math.inf      # too few intervals to judge


def test_convergence_measure_is_relative_spread_of_tail():
    acc = LyapunovAccumulator(k=1, t0=0.0)
    # Stretch e^1 per 1-s interval except the first -> running estimate (m-1)/m.
    acc.renormalise(1.0, np.array([[1.0]]))
    for m in range(2, 101):
        acc.renormalise(float(m), np.array([[math.e]]))
    hist = acc.history[:, 0]
    np.testing.assert_allclose(hist, (np.arange(1, 101) - 1) / np.arange(1, 101))
    expected = (hist[-1] - hist[-20]) / hist[-1]   # last 20 % of 100 intervals
    assert acc.convergence(window_fraction=0.2) == pytest.approx(expected)
    assert acc.converged(tol=0.01) and not acc.converged(tol=0.001)


# --- streaming ----------------------------------------------------------------------

class RecordingFlow(OdeTangentFlow):
    """An OdeTangentFlow that keeps the state after every RK4 substep taken with tangent
    vectors: the batch's own trajectory, for a stream to be fed."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.times, self.states = [], []

    def _rk4_step(self, t, x, Q, h):
        x_new, Q_new = super()._rk4_step(t, x, Q, h)
        if Q.shape[1] > 0:
            if not self.times:
                self.times.append(t)
                self.states.append(x)
            self.times.append(t + h)
            self.states.append(x_new)
        return x_new, Q_new


def recorded_batch(n_intervals, k=3, max_step=LORENZ_STEP):
    """(batch result, its substep times [s], its states) from the settled Lorenz start."""
    flow = RecordingFlow(lorenz_rhs, lorenz_jacobian, dim=3, max_step=max_step)
    batch = lyapunov_spectrum(flow, LORENZ_X0, settle_time=LORENZ_SETTLE,
                              n_intervals=n_intervals, interval=LORENZ_INTERVAL, k=k)
    return batch, np.array(flow.times), np.array(flow.states)


STREAM_INTERVALS = 400


@pytest.fixture(scope="module")
def lorenz_batch_and_trajectory():
    return recorded_batch(STREAM_INTERVALS)


def test_stream_fed_every_step_reproduces_batch(lorenz_batch_and_trajectory):
    batch, times, states = lorenz_batch_and_trajectory
    stream = StreamingLyapunov(lorenz_flow(), interval=LORENZ_INTERVAL, k=3)
    assert all(stream.feed(t, x) for t, x in zip(times, states))
    assert stream.intervals_done == STREAM_INTERVALS
    # Fed the batch's own substep states, both integrate Q along one trajectory: no chaotic
    # growth separates them (tangent directions converge), only the substep times round apart.
    np.testing.assert_allclose(stream.exponents, batch.exponents, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(stream.history, batch.history, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(stream.history_t, batch.history_t, rtol=1e-12)
    res = stream.result()
    assert res.converged == batch.converged
    assert res.convergence == pytest.approx(batch.convergence, rel=1e-6)
    np.testing.assert_array_equal(res.final_state, states[-1])


def test_stream_fed_every_tenth_step_stays_close(lorenz_batch_and_trajectory):
    batch, times, states = lorenz_batch_and_trajectory
    # 0.1-s samples with 0.25-s intervals: boundaries fall between samples.  Along one
    # trajectory from the same tangent vectors the exponents do not depend on where the
    # renormalisations fall (QR of the same products), so the batch's (0.5 s) is the reference;
    # what differs is the model's 0.1-s excursions from each sample.
    interval = 0.25
    stream = StreamingLyapunov(lorenz_flow(), interval=interval, k=3)
    for t, x in zip(times[::10], states[::10]):
        stream.feed(t, x)
    assert stream.intervals_done == 2 * STREAM_INTERVALS
    np.testing.assert_allclose(stream.exponents, batch.exponents, rtol=1e-3, atol=1e-4)


@pytest.mark.slow
def test_stream_shadows_data_from_a_different_integrator():
    # Data from a finer integrator (h = 0.0025 s) than the stream's model (h = 0.01 s),
    # sampled every 0.02 s: model and data states genuinely differ between samples.
    reference, times, states = recorded_batch(200, k=1, max_step=0.0025)
    stream = StreamingLyapunov(lorenz_flow(max_step=0.01), interval=LORENZ_INTERVAL)
    for t, x in zip(times[::8], states[::8]):
        stream.feed(t, x)
    # Same trajectory, tangent dynamics integrated more coarsely: agreement ~1e-4.
    assert stream.exponents[0] == pytest.approx(reference.exponents[0], rel=0.01)


def test_stream_fed_a_steady_state_uses_the_jacobian_there():
    # Feeding the (unstable) fixed point C+ for 200 s: shadowing keeps the tangent dynamics
    # linearised at C+, so the exponents are the real parts of J(C+)'s eigenvalues
    # (0.0940 +- 10.19i, -13.855).  A free-running model would drift onto the attractor.
    c = math.sqrt(BETA * (RHO - 1.0))
    fixed_point = np.array([c, c, RHO - 1.0])
    eig_real = np.sort(np.linalg.eigvals(lorenz_jacobian(0.0, fixed_point)).real)[::-1]
    stream = StreamingLyapunov(lorenz_flow(), interval=LORENZ_INTERVAL, k=3)
    for i in range(2001):
        stream.feed(0.1 * i, fixed_point)
    l1, _, l3 = stream.exponents
    # lambda_1 of the complex pair carries an O(1/T) alignment term: ~3.5 % at T = 200 s.
    assert l1 == pytest.approx(eig_real[0], rel=0.05)
    assert l3 == pytest.approx(eig_real[2], rel=1e-3)


def test_stream_rejects_bad_samples_without_changing_the_estimate(
        lorenz_batch_and_trajectory):
    batch, times, states = lorenz_batch_and_trajectory
    n = 2000
    clean = StreamingLyapunov(lorenz_flow(), interval=LORENZ_INTERVAL, k=3)
    dirty = StreamingLyapunov(lorenz_flow(), interval=LORENZ_INTERVAL, k=3)
    bad = 0
    for i, (t, x) in enumerate(zip(times[:n], states[:n])):
        clean.feed(t, x)
        assert dirty.feed(t, x)
        if i % 100 == 50:
            assert not dirty.feed(t, x + 1.0)                    # repeated time
            assert not dirty.feed(t - 0.005, x)                  # time going back
            assert not dirty.feed(t + 1e-4, [np.nan, 0.0, 0.0])  # non-finite state
            assert not dirty.feed(np.inf, x)                     # non-finite time
            assert not dirty.feed(t + 1e-4, x[:2])               # wrong shape
            assert not dirty.feed("soon", x)                     # not a time at all
            bad += 6
    assert dirty.rejected_count == bad and clean.rejected_count == 0
    np.testing.assert_array_equal(dirty.exponents, clean.exponents)
    # Samples span 1999 steps of 0.01 s = 19.99 s -> boundaries at 0.5, 1.0, ..., 19.5 s.
    assert dirty.intervals_done == clean.intervals_done == 39


def test_stream_gap_resets_and_settles_again(lorenz_batch_and_trajectory):
    _, times, states = lorenz_batch_and_trajectory
    settle = 1.0
    stream = StreamingLyapunov(lorenz_flow(), interval=LORENZ_INTERVAL, k=1,
                               settle_time=settle, max_gap=0.5)
    n_first = 1001                                   # samples over 10 s
    for t, x in zip(times[:n_first], states[:n_first]):
        stream.feed(t, x)
    # 10 s of samples, 1 s settling -> 9 s / 0.5 s intervals.
    assert stream.intervals_done == 18
    assert stream.history_t[0] == pytest.approx(times[0] + settle + LORENZ_INTERVAL)
    # Skip 1 s (> max_gap): the estimator resets and the settling starts again.
    resume = n_first + 100
    assert stream.feed(times[resume], states[resume])
    assert stream.reset_count == 1 and stream.intervals_done == 0
    assert np.all(np.isnan(stream.exponents))
    for t, x in zip(times[resume + 1:resume + 301], states[resume + 1:resume + 301]):
        stream.feed(t, x)
    assert stream.intervals_done == 4                # 3 s of samples - 1 s settling
    assert stream.history_t[0] == pytest.approx(times[resume] + settle + LORENZ_INTERVAL)
    assert stream.rejected_count == 0


def test_history_capacity_bounds_the_history_not_the_estimate(lorenz_batch_and_trajectory):
    _, times, states = lorenz_batch_and_trajectory
    full = StreamingLyapunov(lorenz_flow(), interval=LORENZ_INTERVAL, k=2, history_capacity=None)
    bounded = StreamingLyapunov(lorenz_flow(), interval=LORENZ_INTERVAL, k=2, history_capacity=7)
    for t, x in zip(times[:3001], states[:3001]):
        full.feed(t, x)
        bounded.feed(t, x)
    assert full.intervals_done == bounded.intervals_done == 60       # 30 s / 0.5 s
    assert len(full.history) == 60 and len(bounded.history) == 7
    np.testing.assert_array_equal(bounded.history, full.history[-7:])
    np.testing.assert_array_equal(bounded.history_t, full.history_t[-7:])
    assert len(bounded.result().orthonormality_error) == 7
    # the exponents use the full sums, not the kept window
    np.testing.assert_array_equal(bounded.exponents, full.exponents)



# --- uncertainty, verdict and stopping rule ---------------------------------------------------

def test_growth_variance_matches_the_spread_of_a_synthetic_estimate():
    # S_m = lambda t_m + sqrt(D) W(t_m) + b_m (b iid, variance v_b): the structure of a chaotic
    # log stretch.  The variogram estimate must match the Monte-Carlo variance of S(T)/T,
    # where naive statistics of the per-interval rates are dominated by the b terms.
    rng = np.random.default_rng(7)
    lam, diffusion, v_b, dt, n, runs = 0.9, 0.0125, 1.3, 0.5, 400, 400
    t_total = n * dt
    estimates, variances = [], []
    for _ in range(runs):
        walk = np.cumsum(rng.normal(0.0, math.sqrt(diffusion * dt), n))
        s = np.concatenate([[0.0], lam * dt * np.arange(1, n + 1) + walk + rng.normal(0.0, math.sqrt(v_b), n)])
        estimates.append(s[-1] / t_total)
        variances.append(growth_variance(s[:, None], dt, t_total)[0])
    empirical = np.var(estimates, ddof=1)
    exact = (diffusion * t_total + v_b) / t_total ** 2          # b_0 = 0: one end random
    assert empirical == pytest.approx(exact, rel=0.2)
    assert np.mean(variances) == pytest.approx(exact, rel=0.35)  # c = 2 v_b: slightly high
    naive = np.var(np.diff(s) / dt, ddof=1) / n                  # iid standard error squared
    assert naive > 10 * exact                                    # what the fit avoids
    covered = np.abs(np.array(estimates) - lam) <= 1.96 * np.sqrt(variances)
    assert 0.90 <= covered.mean() <= 0.995


def test_growth_variance_needs_enough_intervals():
    assert np.isnan(growth_variance(np.zeros((MIN_CI_INTERVALS, 2)), 0.5, 10.0)).all()
    # an exactly linear log stretch (a normal linear flow) has no error to speak of
    assert growth_variance(np.outer(np.arange(MIN_CI_INTERVALS + 1), [0.3]), 0.5, 20.0)[0] < 1e-30


def test_verdict_needs_the_interval_to_exclude_zero():
    assert lyapunov_verdict(0.1, 0.5)[0] == "chaotic"
    assert lyapunov_verdict(-0.5, -0.1)[0] == "periodic"
    verdict, reason = lyapunov_verdict(-0.1, 0.2, 0.9)
    assert verdict == "undetermined" and "contains 0" in reason and "90 %" in reason
    verdict, reason = lyapunov_verdict(math.nan, math.nan)
    assert verdict == "undetermined" and "too few" in reason


@pytest.fixture(scope="module")
def lorenz_on_attractor():
    return LorenzFlow().advance_state(0.0, LORENZ_X0, LORENZ_SETTLE)


@pytest.fixture(scope="module")
def lorenz_starts(lorenz_on_attractor):
    """The settled Lorenz state and copies scaled by 1 + i 1e-9: starts that differ at the 1e-9 level."""
    return [lorenz_on_attractor * (1.0 + i * PERTURBATION) for i in range(N_STARTS)]


@pytest.mark.parametrize("case, expected, start", [pytest.param("lorenz", "chaotic", i, marks=pytest.mark.chaotic)
                                                    for i in range(N_STARTS)]
                         + [("damped", "periodic", 0), ("centre", "undetermined", 0)])
def test_result_verdict_and_interval(lorenz_starts, case, expected, start):
    if case == "lorenz":
        res = lyapunov_spectrum(LorenzFlow(), lorenz_starts[start], n_intervals=200, interval=LORENZ_INTERVAL)
    else:
        omega, zeta = 2.0, (0.1 if case == "damped" else 0.0)
        A = np.array([[0.0, 1.0], [-omega ** 2, -2 * zeta * omega]])
        res = lyapunov_spectrum(OdeTangentFlow(lambda t, x: A @ x, lambda t, x: A, dim=2, max_step=0.02),
                                [1.0, 0.0], n_intervals=400, interval=1.0)
    low, high = res.max_lyapunov_ci
    assert low < res.max_lyapunov < high
    assert res.verdict == expected, res.verdict_reason
    assert res.intervals == len(res.history) and res.stopped_by == "intervals"
    assert res.stderr[0] > 0 and 2 * 2.0 * res.stderr[0] < high - low < 2 * 2.5 * res.stderr[0]
    if case == "damped":
        assert low < -0.2 < high                  # -zeta omega
    if case == "centre":
        assert low < 0.0 < high                   # lambda = 0 for a centre


def test_too_short_a_run_has_no_interval():
    res = lyapunov_spectrum(LorenzFlow(), LORENZ_X0, n_intervals=MIN_CI_INTERVALS - 1, interval=LORENZ_INTERVAL)
    assert np.isnan(res.max_lyapunov_ci).all() and np.isnan(res.stderr).all()
    assert res.verdict == "undetermined" and "too few" in res.verdict_reason


@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(N_STARTS))
@pytest.mark.parametrize("rule, reason", [(StoppingRule(target_ci=0.05, chunk_intervals=15), "target_ci"),
                                          (StoppingRule(rel_ci=0.05, chunk_intervals=15), "rel_ci")])
def test_stopping_rule_runs_until_the_interval_is_narrow(lorenz_starts, rule, reason, start):
    flow, x0 = LorenzFlow(), lorenz_starts[start]
    res = lyapunov_spectrum(flow, x0, n_intervals=100, interval=LORENZ_INTERVAL, stop=rule)
    half = 0.5 * (res.ci_high[0] - res.ci_low[0])
    assert res.stopped_by == reason and res.intervals > 100 and (res.intervals - 100) % rule.chunk_intervals == 0
    assert half <= (0.05 if reason == "target_ci" else 0.05 * res.max_lyapunov)
    # the check one chunk earlier was not yet narrow enough
    earlier = lyapunov_spectrum(flow, x0, n_intervals=res.intervals - rule.chunk_intervals,
                                interval=LORENZ_INTERVAL)
    assert 0.5 * (earlier.ci_high[0] - earlier.ci_low[0]) > (0.05 if reason == "target_ci" else 0.05 * earlier.max_lyapunov)
    # Chunked and fixed runs make the same calls on the same floats in one process: exact by construction.
    fixed = lyapunov_spectrum(flow, x0, n_intervals=res.intervals, interval=LORENZ_INTERVAL)
    np.testing.assert_array_equal(res.exponents, fixed.exponents)
    np.testing.assert_array_equal(res.final_state, fixed.final_state)
    assert res.max_lyapunov_ci == fixed.max_lyapunov_ci


@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(N_STARTS))
def test_stopping_rule_limits(lorenz_starts, start):
    flow, x0 = LorenzFlow(), lorenz_starts[start]
    run = lambda rule, n=100: lyapunov_spectrum(flow, x0, n_intervals=n,  # noqa: E731
                                                interval=LORENZ_INTERVAL, stop=rule)
    capped = run(StoppingRule(target_ci=1e-6, max_intervals=260))
    assert (capped.stopped_by, capped.intervals) == ("max_intervals", 260)
    timed = run(StoppingRule(target_ci=1e-6, max_wall_s=1e-9))
    assert (timed.stopped_by, timed.intervals) == ("time_limit", 100)      # checked after the first chunk
    assert run(StoppingRule()).intervals == 100 and run(StoppingRule()).stopped_by == "intervals"
    assert run(StoppingRule(target_ci=10.0)).stopped_by == "target_ci"     # already narrow at 100
    assert (run(StoppingRule(max_intervals=50)).intervals, run(StoppingRule(max_intervals=50)).stopped_by) == (
        50, "max_intervals")
    for bad in ({"target_ci": 0.0}, {"rel_ci": -1.0}, {"max_intervals": 0}, {"max_wall_s": math.nan}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            StoppingRule(**bad)


def test_stream_reports_the_same_interval_as_the_batch(lorenz_batch_and_trajectory):
    batch, times, states = lorenz_batch_and_trajectory
    stream = StreamingLyapunov(lorenz_flow(), interval=LORENZ_INTERVAL, k=3)
    assert np.isnan(stream.max_lyapunov_ci).all() and stream.verdict == "undetermined"
    for t, x in zip(times, states):
        stream.feed(t, x)
    np.testing.assert_allclose(stream.max_lyapunov_ci, batch.max_lyapunov_ci, rtol=1e-6)
    np.testing.assert_allclose(stream.stderr, batch.stderr, rtol=1e-6)
    assert stream.verdict == batch.verdict == "chaotic" and "lies above 0" in stream.verdict_reason
    res = stream.result()
    assert res.stopped_by == "stream" and res.max_lyapunov_ci == stream.max_lyapunov_ci
    assert res.intervals == STREAM_INTERVALS


def test_lorenz_interval_coverage():
    """A small version of bench/lyapunov_coverage.py: 80 runs of 100 intervals (50 s) from
    points 20 s apart on the attractor with random initial tangent vectors; the reference is
    one run 20 times longer.  The bench measured 99.7 % (300 runs) at this length: short
    Lorenz runs are conservative (sd/se 0.84); 96.0 % at 500 intervals."""
    flow, rng = LorenzFlow(), np.random.default_rng(3)
    x = flow.advance_state(0.0, LORENZ_X0, LORENZ_SETTLE)
    reference = lyapunov_spectrum(flow, x, n_intervals=2000, interval=LORENZ_INTERVAL).max_lyapunov
    assert reference == pytest.approx(LORENZ_EXPONENTS[0], abs=0.02)
    estimates, errors, covered = [], [], []
    for _ in range(80):
        x = flow.advance_state(0.0, x, 20.0)
        res = lyapunov_spectrum(flow, x, n_intervals=100, interval=LORENZ_INTERVAL, Q0=rng.standard_normal((3, 1)))
        low, high = res.max_lyapunov_ci
        estimates.append(res.max_lyapunov)
        errors.append(res.stderr[0])
        covered.append(low <= reference <= high)
    assert 0.88 <= np.mean(covered) <= 1.0
    # calibrated: the stated error matches the run-to-run spread (bench: ratio 0.84)
    assert 0.7 <= np.std(estimates, ddof=1) / np.mean(errors) <= 1.3


def test_alignment_intervals_remove_the_start_up_transient():
    # Non-normal linear flow: lambda_1 = -0.1 1/s, but a vector started along e2 first grows
    # (transient amplification by the coupling 10), which biases a short finite-time estimate.
    A = np.array([[-0.1, 10.0], [0.0, -1.0]])
    flow = OdeTangentFlow(lambda t, x: A @ x, lambda t, x: A, dim=2, max_step=0.05)
    run = lambda align: lyapunov_spectrum(flow, [0.0, 0.0], n_intervals=40, interval=1.0,  # noqa: E731
                                          Q0=np.array([[0.0], [1.0]]), align_intervals=align)
    plain, aligned = run(0), run(20)
    assert plain.max_lyapunov - (-0.1) > 0.03                    # ln(10 / 0.9) / 40 s: +0.06
    assert abs(aligned.max_lyapunov - (-0.1)) < 1e-3
    assert aligned.history_t[0] == pytest.approx(21.0) and aligned.intervals == 40
    with pytest.raises(ValueError, match="align_intervals"):
        run(-1)
