"""Chaos from measured series (drillstring_analysis.chaos.data).

Reference values: Lorenz (sigma 10, rho 28, beta 8/3) lambda_max = 0.906 1/s (Sprott 2003,
also this package's tangent-space estimator: 0.904); Henon (a 1.4, b 0.3) 0.419 per iteration;
the others as cited in data_chaos.reference_series.  The Lorenz record is a fixed file
(test/data/lorenz_xy.npz, made by test/data/make_series.py): an orbit integrated here would differ
between machines after ~30 s.  The benchmark's classes (reference_series) are checked with
properties that hold for any seed, at three seeds; the drill-string checks (slow) compare with
the tangent-space lambda of the model itself.
"""
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from drillstring_analysis.chaos.data import analyse, analysis, embedding, jacobian, reference_series, surrogates, zero_one
from drillstring_analysis.chaos.data import divergence
from drillstring_analysis.chaos.data.divergence import DivergenceCurve, scaling_region

LORENZ_LAMBDA = 0.906
HENON_LAMBDA = 0.419
LORENZ_RECORD = Path(__file__).resolve().parent / "data" / "lorenz_xy.npz"
#: Seeds at which the any-seed properties are checked (the first in the quick tier).
SEEDS = [0, pytest.param(1, marks=pytest.mark.slow), pytest.param(2, marks=pytest.mark.slow)]


def lorenz_record(n=10_000, channels=("x",)):
    """The fixed Lorenz record (dt 0.01 s): (n,) for one channel, (n, channels) for several."""
    with np.load(LORENZ_RECORD) as data:
        cols = [np.asarray(data[c][:n], dtype=float) for c in channels]
    return cols[0] if len(cols) == 1 else np.column_stack(cols)


def lorenz_x(n=10_000, dt=0.01):
    assert dt == 0.01, "the record is sampled every 0.01 s"
    return lorenz_record(n)


def henon_x(n=500, seed=0):
    x, y = 0.1 * np.random.default_rng(seed).random(), 0.0
    out = np.empty(n + 1000)
    for i in range(len(out)):
        x, y = 1 - 1.4 * x * x + y, 0.3 * x
        out[i] = x
    return out[1000:]


def periodic(n=10_000, dt=0.01):
    """A period-1.0137 s wave with a harmonic (the period is no whole number of samples)."""
    w = 2 * np.pi / 1.0137 * np.arange(n) * dt
    return np.sin(w) + 0.4 * np.sin(2 * w + 1.0)


def quasi_periodic(n=10_000, dt=0.01):
    t = np.arange(n) * dt
    return np.sin(2 * np.pi * t) + 0.7 * np.sin(2 * np.pi * (np.sqrt(5) - 1) / 2 * 1.7 * t)


def with_noise(x, snr_db, seed=5):
    return x + np.random.default_rng(seed).normal(size=x.shape) * x.std() * 10 ** (-snr_db / 20)


@pytest.fixture(scope="module")
def lorenz():
    return lorenz_record()


@pytest.fixture(scope="module")
def lorenz_result(lorenz):
    return analyse(lorenz, 0.01)


# ----------------------------------------------------------------------------- targets

def test_lorenz_lambda_within_10_percent_with_automatic_region(lorenz_result):
    r = lorenz_result
    assert r.verdict == "chaotic", r.reasons
    assert abs(r.max_lyapunov - LORENZ_LAMBDA) < 0.10 * LORENZ_LAMBDA, r.max_lyapunov
    low, high = r.max_lyapunov_range
    assert 0 < low <= r.max_lyapunov <= high
    assert r.details["scaling_region"]
    fitted = [c for c in r.curves if c.method == "rosenstein" and c.dimension == r.details["dimension_per_channel"]][0]
    start, end = fitted.region
    assert end - start > 1.0 and end < 8.0        # the linear part, before the saturation at ~5 s
    assert r.embedding_dimension == 3
    assert r.zero_one_K > 0.95


@pytest.mark.parametrize("seed", SEEDS)
def test_henon_lambda_within_10_percent_at_2000_and_15_at_500_iterations(seed):
    r = analyse(henon_x(2000, seed), 1.0)
    assert r.verdict == "chaotic", r.reasons
    assert r.max_lyapunov == pytest.approx(HENON_LAMBDA, rel=0.10)
    assert r.delay_s == 1.0 and r.embedding_dimension == 2
    assert r.zero_one_K > 0.95
    assert not r.details["lambda_rough"] and r.details["lambda_spread"] < 0.05
    assert not any(reason.startswith("lambda rough") for reason in r.reasons)
    short = analyse(henon_x(500, seed), 1.0)
    assert short.verdict == "chaotic" and short.max_lyapunov == pytest.approx(HENON_LAMBDA, rel=0.15)


# ----------------------------------------------------------------------------- the benchmark's classes

def bench(name, seed, periods=200, rate=40):
    series = reference_series.BY_NAME[name]
    x, dt = series.make(periods, rate, seed)
    return analyse(x, dt), dt, series


#: name -> (period [time units] of the cycle, peak-to-peak amplitude [signal units]), from the
#: generators: the periodic wave's 1.0137 with amplitude 2.29 (max - min of sin w + 0.4 sin(2w + 1)),
#: van der Pol mu = 2: 7.63 and 2 x 2.02 (Strogatz, Sec. 7.5), the stick-slip rig: 2.6 Hz, 0 .. 197 rpm
#: (its noise-free cycle).
LIMIT_CYCLES = {"periodic": (1.0137, 2.29), "van_der_pol": (7.63, 4.04), "stick_slip": (1 / 2.6, 197.0)}


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", sorted(LIMIT_CYCLES))
def test_noisy_limit_cycles_are_regular_with_their_period_and_amplitude(name, seed):
    r, _, _ = bench(name, seed, periods=60)
    assert r.verdict == "regular" and r.regime == "limit cycle", r.reasons
    cycle, (period, amplitude) = r.details["limit_cycle"], LIMIT_CYCLES[name]
    assert cycle["period_s"] == pytest.approx(period, rel=0.02)
    assert cycle["amplitude"] == pytest.approx(amplitude, rel=0.06)    # + the noise's peaks, - the filter's
    assert cycle["variation_percent"] < 5.0                              # 1-3 % noise and jitter


@pytest.mark.parametrize("seed", SEEDS)
def test_quasi_periodic_is_regular_but_no_limit_cycle(seed):
    r, _, _ = bench("quasi_periodic", seed, periods=100)
    assert r.verdict == "regular", r.reasons
    assert r.regime == "regular" and "limit_cycle" not in r.details
    assert r.details["cycles"]["amplitude_variation_percent"] > 20      # the beat of the two frequencies
    assert r.max_lyapunov < 0.05                # no divergence (bounded: the long-time slope, <= 0)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", ["white", "ar1", "pink"])
def test_noise_is_never_chaos(name, seed):
    r, _, _ = bench(name, seed, periods=250)
    assert r.verdict in ("noise", "undetermined"), r.reasons
    assert r.regime != "limit cycle"


@pytest.mark.slow
def test_noise_is_noise():
    """At the seeds tried the noise processes are called noise (a 5 % surrogate accident would
    make one undetermined, never chaotic: the test above)."""
    for name in ("white", "ar1", "pink"):
        r, _, _ = bench(name, 3, periods=250)
        assert r.verdict == "noise", (name, r.reasons)
        assert r.surrogate_rank > 0                 # the data are no more predictable than the surrogates


@pytest.mark.chaotic
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name, periods, rate", [("logistic", 2000, 1), ("lozi", 2000, 1)])
def test_chaotic_systems_other_than_lorenz_and_henon(name, periods, rate, seed):
    """A 1-D map and a piecewise-linear 2-D map (the phase-coherent flow, Rossler, is the test
    below), each from three initial conditions: chaotic, lambda within 15 % of the literature and,
    at about 500 mean periods, not rough."""
    r, _, series = bench(name, seed, periods, rate)
    assert r.verdict == "chaotic", r.reasons
    assert r.max_lyapunov == pytest.approx(series.lambda_max, rel=0.15)
    assert r.details["lambda_trusted_record"] and not r.details["lambda_rough"]
    assert not any(reason.startswith("lambda rough") for reason in r.reasons)
    assert r.regime == "chaotic" and not r.details["cycles"]["limit_cycle"]


# ----------------------------------------------------------------------------- the cases

@pytest.fixture(scope="module")
def stick_slip_record():
    """18 s of bit speed at 1 kHz (the lab record's length and rate), seed 0."""
    return reference_series.stick_slip()


def test_stick_slip_record_is_a_limit_cycle(stick_slip_record):
    rpm, dt = stick_slip_record
    assert len(rpm) == pytest.approx(18_000, rel=0.01) and dt == pytest.approx(1e-3, rel=0.01)
    r = analyse(rpm, dt)
    assert r.verdict == "regular" and r.regime == "limit cycle", r.reasons
    cycle = r.details["limit_cycle"]
    assert 1 / cycle["period_s"] == pytest.approx(2.6, rel=0.02)
    assert cycle["amplitude"] == pytest.approx(197.0, rel=0.06) and cycle["variation_percent"] < 5


def test_a_4_s_window_is_undetermined_too_short(stick_slip_record):
    rpm, dt = stick_slip_record
    r = analyse(rpm[-4000:], dt)
    assert r.verdict == "undetermined" and r.reasons[0].startswith("too short: 10.")
    assert json.loads(json.dumps(r.summary(), allow_nan=False))["max_lyapunov"] is None


@pytest.mark.slow
@pytest.mark.chaotic
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rossler_at_60_samples_per_period(seed):
    """20,000 samples at 60 per mean period (the 0-1 test gives K ~ 0.5 here and does not veto):
    chaotic, lambda within 15 % -- the local-Jacobian value; the divergence slope alone moved by
    -35 .. +11 % over trajectories at 200 periods."""
    r, _, series = bench("rossler", seed, periods=20_000 / 60, rate=60)
    assert r.verdict == "chaotic", r.reasons
    assert r.max_lyapunov == pytest.approx(series.lambda_max, rel=0.15)
    assert r.regime == "chaotic" and not r.details["cycles"]["limit_cycle"]


@pytest.mark.chaotic
@pytest.mark.parametrize("seed", SEEDS)
def test_forced_oscillator_lambda_from_local_jacobians(seed):
    """Ueda's oscillator at 200 periods x 40 samples, three initial conditions: chaotic, lambda
    from the local Jacobians (the mean of the companion and the full fit) where they agree with
    the divergence slope, near Sprott's 0.1034.  The bound is not 15 %: the record's own
    finite-time lambda has a standard deviation of 8.5 % at 200 periods (bench/data_chaos.py
    --spread), and the estimate lay at -18 .. -4 % over seeds 0-2 in the benchmark (the
    companion form alone: -35 .. +1 %), and at -32 .. 0 % over seeds 0-5 on the orbits another
    BLAS kernel integrates (OPENBLAS_CORETYPE=Sandybridge: seed 1 at -32 %, its divergence
    slopes -42 %)."""
    r, _, series = bench("ueda", seed, periods=200, rate=40)
    assert r.verdict == "chaotic", r.reasons
    assert r.details["lambda_method"] == "local Jacobians"
    assert r.max_lyapunov == pytest.approx(series.lambda_max, rel=0.4)
    assert r.max_lyapunov == pytest.approx(np.mean([r.details["lambda_jacobian_companion"],
                                                    r.details["lambda_jacobian_full"]]), rel=1e-12)
    low, high = r.max_lyapunov_range
    assert low <= r.details["lambda_divergence"] <= high and low <= r.max_lyapunov <= high


@pytest.mark.chaotic
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_full_jacobians_give_the_exponents_of_a_map_and_a_flow(seed):
    """The full m x m Jacobian of the map over half a delay (one sample when the delay is 1): Henon in two delay coordinates, 0.4192
    (Sprott 2003; its shift row is fitted too, not given); Lorenz x at 40 samples per period in
    three, 0.9056 -- Lorenz's own finite-time lambda varies by 0.9 % at 200 periods, the estimate
    by -10 .. +1 % over seeds in the benchmark."""
    h = henon_x(5000, seed)
    assert jacobian.full_jacobian_growth((h - h.mean()) / h.std(), 1, 2, 1.0, 0)[0] == pytest.approx(0.4192, rel=0.05)
    x, dt = reference_series.lorenz(200, 40, seed)
    lam, error = jacobian.full_jacobian_growth((x - x.mean()) / x.std(), (3,), 3, dt, 40)
    assert lam == pytest.approx(0.9056, rel=0.15) and 0.0 < error < 0.1 * lam
    assert np.isnan(jacobian.full_jacobian_growth(h[:30], 1, 2, 1.0, 0)[0])      # too short for the fit


@pytest.mark.chaotic
@pytest.mark.parametrize("seed", SEEDS)
def test_local_jacobians_step_out_of_an_embedding_with_false_neighbours(seed):
    """Ueda's x (attractor dimension 2.67) in 3 delay coordinates folds the attractor onto
    itself: fits across the fold make lambda many times Sprott's 0.1034 (x 9.5 .. 10.3 for the
    full fit over seeds 0-4).  Held against a divergence slope 30 % low (as Ueda's are), the
    fits step up while a coordinate more divides lambda by FALSE_NEIGHBOUR_DROP, to 5, where
    both lie at 0.65-1.06 times it over seeds 0-5 and two BLAS kernels' orbits (the record's own
    finite-time spread included), below 1.4: in 4 coordinates they are still 1.65-2.5 times it.
    A fit inside the agreement band is kept as it is."""
    x, dt = reference_series.ueda(200, 40, seed)
    x = (x - x.mean()) / x.std()
    folded = jacobian.full_jacobian_growth(x, (6,), 3, dt, 40)[0]
    assert folded > 4 * 0.1034
    fits = analysis._jacobian_fits(0.7 * 0.1034, x[:, None], dt, (6,), 3, 40, True)
    assert 0.5 < fits["full"][0] / 0.1034 < 1.4
    assert 0.5 < fits["companion"][0] / 0.1034 < 1.4
    trusting = analysis._jacobian_fits(folded, x[:, None], dt, (6,), 3, 40, True)
    assert trusting["full"][0] == folded


@pytest.mark.chaotic
@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow), pytest.param(2, marks=pytest.mark.slow)])
def test_a_record_coarser_than_its_fast_band_is_interpolated(seed):
    """Chua's circuit at 40 samples per median period has 90 % of its power below 6.4 times
    the median frequency, so 6 samples per cycle of its spiral: the analysis interpolates it
    (band-limited) to FAST_BAND_SAMPLES per such cycle, and lambda comes within 20 % of Sprott's
    0.3271 (-1 .. +10 % over seeds; without the interpolation the fits gave -40 .. +25 % and
    the divergence slopes were 22-25 % low).  An aliased record (the Henon map, white noise)
    is analysed as it is."""
    series = reference_series.BY_NAME["chua"]
    x, dt = series.make(200, 40, seed)
    r = analyse(x, dt)
    assert r.details["upsampled"] and r.details["analysis_dt_s"] < dt
    assert r.verdict == "chaotic", r.reasons
    assert r.max_lyapunov == pytest.approx(series.lambda_max, rel=0.2)
    assert r.details["lambda_trusted_record"]                   # 40 recorded samples per period
    f_mean, f_fast, _ = analysis.power_quantiles(x, dt)
    assert f_fast / f_mean > 4.0
    for x in (henon_x(5000, seed), np.random.default_rng(seed).normal(size=5000)):
        assert not analyse(x, 1.0).details.get("upsampled", False)


def test_compiled_separations_are_the_distances_of_the_pairs_steps_later():
    """The divergence curves' kernel: |y[j + k] - y[i + k]| for every reference i, neighbour j
    and step k, against numpy's norm of the same pairs (a sum of squares in another order)."""
    rng = np.random.default_rng(0)
    y = rng.normal(size=(500, 4))
    refs, steps = np.arange(0, 400, 7), np.array([0, 1, 5, 40, 99])
    nbr = rng.integers(0, 400, (len(refs), 3))
    got = divergence._separations(y, refs, nbr, steps)
    want = np.linalg.norm(y[nbr[:, :, None] + steps] - y[refs[:, None, None] + steps], axis=-1)
    assert got.shape == (len(refs), 3, len(steps))
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=0)


def test_local_jacobians_of_a_series_held_exactly_flat_give_nan_without_warnings():
    """A stuck phase held exactly (a pulse train: flat between pulses) fits a flat local map, which
    annihilates the tangent vector: no growth rate exists, and log(0) must not reach the caller."""
    x = np.zeros(4000)
    x[::50] = 1.0
    x = (x - x.mean()) / x.std()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lam, error = jacobian.local_jacobian_growth(x, 5, 3, 0.01, 20)
    assert np.isnan(lam) and np.isnan(error)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_local_jacobians_of_maps_with_known_exponents(seed):
    """Closed forms: the logistic map at r = 4 in one coordinate has lambda = ln 2 exactly (its
    Jacobian 4 - 8x is fitted, not given); Henon in two, 0.4192 (Sprott 2003)."""
    x, _ = reference_series.logistic(5000, 1, seed)
    lam = jacobian.local_jacobian_lambda((x - x.mean()) / x.std(), 1, 1, 1.0, 0)
    assert lam == pytest.approx(np.log(2.0), rel=0.03)
    h = henon_x(5000, seed)
    assert jacobian.local_jacobian_lambda((h - h.mean()) / h.std(), 1, 2, 1.0, 0) == pytest.approx(0.4192, rel=0.05)
    assert np.isnan(jacobian.local_jacobian_lambda(h[:30], 1, 2, 1.0, 0))      # too short for the fit


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lambda_standard_error_falls_as_one_over_root_length(seed):
    """Henon in two coordinates: the batch-means standard error of the local growth rates' mean
    falls like 1 / sqrt(steps): 500 -> 4000 steps is sqrt(8) = 2.83 (2.5-3.3 at seeds 0-3), and
    at 4000 it is 1-2 % of lambda."""
    h = henon_x(4020, seed)
    unit = lambda v: (v - v.mean()) / v.std()
    lam_short, error_short = jacobian.local_jacobian_growth(unit(h[-520:]), 1, 2, 1.0, 0)
    lam, error = jacobian.local_jacobian_growth(unit(h), 1, 2, 1.0, 0)
    assert 1.8 < error_short / error < 4.5
    assert 0.003 < error / lam < 0.04 and lam == pytest.approx(0.4192, rel=0.05)


@pytest.mark.slow
@pytest.mark.chaotic
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lambda_standard_error_on_a_short_forced_oscillator_record(seed):
    """Ueda at 50 mean periods: from the equations the record's own finite-time lambda spreads
    16 % (one standard deviation, bench/data_chaos.py --spread); the data's standard error,
    which adds the fit's noise, says so (11-26 % at seeds 0-2 and in the benchmark).  A chaotic
    verdict whose error exceeds 15 % says lambda is rough, one within it does not."""
    r, _, _ = bench("ueda", seed, periods=50, rate=40)
    spread = r.details["lambda_spread"]
    assert 0.08 < spread < 0.4
    chaotic = r.verdict == "chaotic"
    assert r.details["lambda_rough"] == chaotic           # 50 periods: below the trusted length anyway
    uncertainty = r.details["lambda_uncertainty"]
    assert uncertainty >= analysis.COVERAGE_FACTOR * spread
    assert any(reason.startswith("lambda rough: uncertainty +-") for reason in r.reasons) == (chaotic and uncertainty > 0.15)
    assert any(reason.startswith("lambda rough: record shorter than 150 mean periods") for reason in r.reasons) == chaotic


# ----------------------------------------------------------------------------- when lambda is rough

def test_expanded_uncertainty_combines_the_standard_error_and_the_fits_difference():
    """U = 2 sqrt(se^2 + (difference / 2)^2) / lambda when both fits were made (lambda: their
    mean), 2 se / lambda with one, NaN with none; a divergence slope's adds the slopes' spread."""
    fits = {"companion": (1.0, 0.03), "full": (1.2, 0.05), "lambda": (1.1, 0.04)}
    assert analysis._expanded_uncertainty(fits) == pytest.approx(2 * np.hypot(0.04, 0.1) / 1.1, rel=1e-12)
    assert analysis._expanded_uncertainty({"full": (0.5, 0.02), "lambda": (0.5, 0.02)}) == pytest.approx(0.08)
    assert np.isnan(analysis._expanded_uncertainty({}))
    # a divergence slope: the slopes' spread over embeddings and radii instead of the fits' difference
    assert analysis._expanded_uncertainty(fits, 0.05) == pytest.approx(2 * np.hypot(0.04 / 1.1, 0.05), rel=1e-12)
    assert analysis._expanded_uncertainty(fits, float("nan")) == pytest.approx(2 * 0.04 / 1.1, rel=1e-12)


@pytest.mark.slow
@pytest.mark.chaotic
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("name", ["ueda", "rossler"])
def test_a_lambda_not_called_rough_is_within_15_percent(name, seed):
    """The forced and the phase-coherent oscillator at 200 mean periods, where a record's own
    lambda spreads 8.5 / 6 % (one standard deviation, bench/data_chaos.py --spread) and one
    standard error as the bar let -15 .. -24 % through as sound (3 of 20 Ueda records, seeds
    3-12): chaotic, and lambda within 15 % of the literature or rough with its uncertainty."""
    r, _, series = bench(name, seed, 200, 40)
    assert r.verdict == "chaotic", r.reasons
    uncertainty = r.details["lambda_uncertainty"]
    assert 0.02 < uncertainty < 0.6
    if uncertainty > analysis.LAMBDA_UNCERTAINTY_MAX:
        assert r.details["lambda_rough"]
    if not r.details["lambda_rough"]:
        assert r.max_lyapunov == pytest.approx(series.lambda_max, rel=0.15)
    else:
        assert any(reason.startswith("lambda rough") for reason in r.reasons)


def test_rough_reasons_name_the_length_the_rate_and_the_error():
    """lambda of a chaotic call is rough below TRUSTED_PERIODS mean periods, on a flow recorded
    below TRUSTED_SAMPLES_PER_PERIOD (interpolated or not), with a standard error above 15 %, or
    with fewer than two divergence curves with a scaling region, each with its reason; a map (a
    sample per iteration, < 8 per period) is not held to the flow's rate."""
    rough = lambda spread, periods, coarse=None, regions=(6, 6): analysis._rough_reasons(spread, periods, coarse, regions)
    assert analysis.TRUSTED_PERIODS == 150 and analysis.TRUSTED_SAMPLES_PER_PERIOD == 20
    assert rough(0.05, 1000.0) == [] and rough(0.05, 150.0) == [] and rough(0.05, 1000.0, regions=(2, 6)) == []
    (short,) = rough(0.05, 149.0)
    assert short.startswith("lambda rough: record shorter than 150 mean periods (149)") and short.endswith("+-5 %")
    (coarse,) = rough(0.05, 1000.0, 10.0)
    assert coarse == "lambda rough: 10 samples per mean period, lambda of a flow needs >= 20"
    (noisy,) = rough(0.2, 1000.0)
    assert noisy.startswith("lambda rough: uncertainty +-20 % (95 %: the local growth rates' standard error and "
                            "the estimator's spread) over 1000 mean periods")
    assert rough(0.15, 1000.0) == []
    (single,) = rough(0.05, 1000.0, regions=(1, 6))
    assert single.startswith("lambda rough: 1 of 6 divergence curves have a scaling region")
    assert len(rough(float("nan"), 50.0, 10.0, (0, 6))) == 4 and "unknown" in rough(float("nan"), 50.0, 10.0)[0]
    # a map is held to its sample count, not to its 2-4 sample "periods"
    assert analysis.TRUSTED_MAP_SAMPLES == 2000
    assert analysis._rough_reasons(0.05, 200.0, None, (6, 6), map_samples=2000) == []
    (short_map,) = analysis._rough_reasons(0.05, 200.0, None, (6, 6), map_samples=1999)
    assert short_map.startswith("lambda rough: a map's record shorter than 2000 samples (1999)")
    coarse_flow = analysis._coarse_flow           # (analysis samples per period, recorded ones)
    assert coarse_flow(10.0, 10.0) and coarse_flow(32.0, 10.0)        # interpolated from 10: still coarse
    assert not coarse_flow(32.0, 20.0) and not coarse_flow(3.0, 3.0)  # fine enough; a map is no flow


@pytest.mark.chaotic
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", ["logistic", "lozi"])
def test_a_short_map_record_is_chaotic_with_a_rough_lambda(name, seed):
    """A map at 500 iterations (the logistic map about 125 mean periods, Lozi about 220: a map's
    "period" is no time scale of it) is below the trusted 2000 samples: the verdict stays
    chaotic, lambda is rough with the record's length and its uncertainty (at 2000
    iterations it is not: test_chaotic_systems_other_than_lorenz_and_henon)."""
    short, _, series = bench(name, seed, 500, 1)
    assert short.verdict == "chaotic", short.reasons
    assert short.details["lambda_rough"] and not short.details["lambda_trusted_record"]
    (reason,) = [r for r in short.reasons if r.startswith("lambda rough: a map's record")]
    assert reason.startswith("lambda rough: a map's record shorter than 2000 samples (500)")
    assert reason.endswith(f"uncertainty +-{100 * short.details['lambda_uncertainty']:.0f} %")


@pytest.mark.slow
@pytest.mark.chaotic
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_flow_sampled_10_times_per_period_is_chaotic_with_a_rough_lambda(seed):
    """Lorenz at 200 mean periods x 10 samples: chaotic, and lambda rough for the rate (the
    local-Jacobian value was +28 / +35 % at seeds 0 / 1 in the benchmark); the rough lambda's
    range spans both estimators."""
    r, _, series = bench("lorenz", seed, 200, 10)
    assert r.verdict == "chaotic", r.reasons
    assert r.details["lambda_rough"] and not r.details["lambda_trusted_record"]
    assert any(reason.startswith("lambda rough: 1") and "samples per mean period" in reason for reason in r.reasons)
    low, high = r.max_lyapunov_range
    assert low <= r.details["lambda_divergence"] <= high and low <= r.max_lyapunov <= high
    assert low <= r.details["lambda_jacobian"] <= high


def _curve(has_region, slope=0.5):
    t = np.linspace(0.0, 1.0, 5)
    return DivergenceCurve("rosenstein", 3, None, t, slope * t, slope, (0.0, 1.0), has_region)


def test_one_region_counts_as_exponential_only_when_the_local_jacobians_confirm_it():
    """Half the curves with a scaling region decide alone; fewer need the local-Jacobian lambda
    (an independent estimator, used only where it agrees with the curves); none never."""
    one = [_curve(True)] + [_curve(False)] * 5
    assert analysis._exponential(False, analysis.JACOBIANS, one)
    assert not analysis._exponential(False, "divergence", one)
    assert not analysis._exponential(False, analysis.JACOBIANS, [_curve(False)] * 6)
    assert analysis._exponential(True, "divergence", [_curve(True)] * 3 + [_curve(False)] * 3)


def test_divergence_consensus_is_the_median_and_spread_of_the_curves_with_a_region():
    curves = [_curve(True, 0.4), _curve(True, 0.5), _curve(True, 0.9), _curve(False, 5.0)]
    median, spread = analysis._divergence_consensus(curves)
    assert median == 0.5 and spread == pytest.approx(np.std([0.4, 0.5, 0.9], ddof=1))
    assert all(np.isnan(analysis._divergence_consensus([_curve(True), _curve(False, 2.0)])))


def test_lorenz_at_30_db_still_chaotic(lorenz):
    r = analyse(with_noise(lorenz, 30), 0.01)
    assert r.verdict == "chaotic", r.reasons
    assert abs(r.max_lyapunov - LORENZ_LAMBDA) < 0.15 * LORENZ_LAMBDA, r.max_lyapunov


@pytest.mark.parametrize("snr_db", [20, 10, 0])
def test_noisy_lorenz_is_never_called_regular_or_noise(lorenz, snr_db):
    r = analyse(with_noise(lorenz, snr_db), 0.01)
    assert r.verdict in ("chaotic", "undetermined"), (snr_db, r.reasons)


@pytest.mark.parametrize("make, bound", [(periodic, 0.1), (quasi_periodic, 0.2)], ids=["periodic", "quasi"])
def test_zero_one_test_regular_at_20_db(make, bound):
    x = with_noise(make(20_000), 20)
    phi, step = zero_one.band_limited(x, 0.01, frequency_hz=1.0)
    assert 4 <= 100 / step <= 8
    k = zero_one.zero_one_test(phi).k
    assert k < bound, k


def test_zero_one_test_chaotic_lorenz(lorenz):
    phi, _ = zero_one.band_limited(lorenz, 0.01, frequency_hz=1 / 0.75)   # the lobe period, 6 samples each
    assert zero_one.zero_one_test(phi).k > 0.95


# ----------------------------------------------------------------------------- building blocks

def test_theiler_neighbours_match_brute_force():
    rng = np.random.default_rng(0)
    y = np.cumsum(rng.normal(size=(600, 3)), axis=0) * 0.1 + rng.normal(size=(600, 3))
    refs = np.arange(0, 600, 7)
    j, d = embedding.neighbours_outside(y, refs, theiler=15, k=3)
    full = np.linalg.norm(y[refs, None, :] - y[None, :, :], axis=-1)          # the O(N^2) reference
    full[np.abs(refs[:, None] - np.arange(600)[None, :]) <= 15] = np.inf
    expect = np.argsort(full, axis=1)[:, :3]
    assert np.array_equal(j, expect)
    assert np.allclose(d, np.take_along_axis(full, expect, axis=1))


def test_delay_and_cao():
    x = embedding.as_channels(henon_x(2000))
    tau, _ = embedding.first_minimum_delay(x[:, 0], 50)
    assert tau == 1
    c = embedding.cao(x, (1,))
    assert c.dimension == 2 and not c.stochastic
    white = embedding.as_channels(np.random.default_rng(0).normal(size=5000))
    assert embedding.cao(white, (1,)).stochastic
    lorenz = embedding.as_channels(lorenz_record(5000))
    tau, _ = embedding.first_minimum_delay(lorenz[:, 0], 100)
    assert 15 <= tau <= 18                          # 0.15-0.18 s, the usual first minimum for Lorenz x


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_benchmark_map_is_embedded_with_a_delay_of_one_iteration(seed):
    """The delay the literature uses for maps, also for Lozi's x, which alternates from one
    iteration to the next (autocorrelation -0.5 at lag 1, so |autocorrelation| stays above 1/e
    there): at a delay of 2 its delay vectors spanned 4 iterations, in one coordinate more."""
    for name in ("henon", "lozi", "ikeda", "logistic"):
        x, _ = reference_series.BY_NAME[name].make(2000, 1, seed)
        assert embedding.first_minimum_delay((x - x.mean()) / x.std(), 50)[0] == 1, name


def test_iaaft_keeps_distribution_and_spectrum(lorenz):
    x = lorenz[:4096]
    s = surrogates.iaaft(x, np.random.default_rng(0))
    assert np.array_equal(np.sort(s), np.sort(x))
    a, b = np.abs(np.fft.rfft(x)), np.abs(np.fft.rfft(s))
    assert np.linalg.norm(a - b) / np.linalg.norm(a) < 0.05
    assert abs(np.corrcoef(x, s)[0, 1]) < 0.5      # a different realisation


def test_scaling_region_of_a_synthetic_curve():
    t = np.linspace(0, 20, 200)
    s = np.minimum(-4 + 0.8 * t, 0.0) + 0.02 * np.sin(7 * t)   # slope 0.8 until saturation at t = 5
    slope, (a, b), found = scaling_region(t, s)
    assert found and abs(slope - 0.8) < 0.02 and b <= 5.0 and b - a > 2.5
    flat = np.full_like(t, -3.0) + 0.01 * np.sin(3 * t)
    assert not scaling_region(t, flat)[2]


def test_scaling_region_of_a_map_starts_after_the_alignment_step():
    """A map's curve rises less over its first step (the separation turns into the unstable
    direction), then at lambda: from ``start`` = one step the slope is lambda, from 0 it is low."""
    t = np.arange(12.0)
    s = np.minimum(-6.0 + 0.25 * np.minimum(t, 1) + 0.45 * np.maximum(t - 1, 0), -1.5)
    slope, (a, _), found = scaling_region(t, s, start=1.0)
    assert found and a >= 1.0 and slope == pytest.approx(0.45, rel=1e-6)
    assert scaling_region(t, s)[0] < 0.44


def test_the_divergence_regions_of_a_map_start_after_one_iteration():
    r = analyse(henon_x(2000), 1.0)
    starts = [c.region[0] for c in r.curves if c.has_region]
    assert len(starts) >= 2 and min(starts) >= analysis.MAP_ALIGNMENT_STEPS


def test_multichannel_embedding_of_lorenz_x_and_y():
    r = analyse(lorenz_record(channels=("x", "y")), 0.01)
    assert r.details["channels"] == 2 and r.embedding_dimension % 2 == 0
    assert r.verdict == "chaotic"
    assert abs(r.max_lyapunov - LORENZ_LAMBDA) < 0.15 * LORENZ_LAMBDA


def test_bad_series_name_the_field():
    with pytest.raises(ValueError, match="dt"):
        analyse(np.arange(1000.0), 0.0)
    with pytest.raises(ValueError, match="NaN"):
        analyse(np.r_[np.ones(999), np.nan], 0.01)
    short = analyse(np.random.default_rng(0).normal(size=100), 0.01)     # too short is no error
    assert short.verdict == "undetermined" and "too short: 100 samples" in short.reasons[0]


def test_summary_is_json_without_nan(lorenz_result):
    text = json.dumps(lorenz_result.summary(), allow_nan=False)
    data = json.loads(text)
    for key in ("max_lyapunov", "max_lyapunov_range", "delay_s", "embedding_dimension", "zero_one_K",
                "surrogate_rank", "verdict", "reasons"):
        assert key in data


# ----------------------------------------------------------------------------- the drill string

def midspan_record(rpm, revolutions=300.0, snr_db=30.0, seed=7):
    """Midspan displacement (x, y) [m] at 200 Hz after 2000 settling revolutions, with white
    sensor noise at ``snr_db``."""
    from drillstring_sim.integration import stepper
    from drillstring_sim.model.config import ModelConfig
    from drillstring_sim.dynamics.modal_system import ModalSystem
    system = ModalSystem.from_config(ModelConfig())
    settle = stepper.simulate(system, rpm, revolutions=2000, sampling="none")
    run = stepper.simulate(system, rpm, revolutions=revolutions, state=settle.final,
                              sampling="rate", sample_rate_hz=200)
    return with_noise(run.points["midspan_displacement"], snr_db, seed)


@pytest.mark.slow
@pytest.mark.parametrize("rpm, verdict", [(45.0, "regular"), (55.0, "chaotic")])
def test_drill_string_midspan_agrees_with_tangent_space_lambda(rpm, verdict):
    from drillstring_analysis.drillstring.operating_point import analyse_point
    from drillstring_sim.model.config import ModelConfig
    # the sign of the tangent-space lambda is the reference (45 rpm periodic, 55 rpm chaotic,
    # thesis Fig. 4.9d); its value at 55 rpm moves with the orbit's last bits, so only the sign is used
    model = analyse_point(ModelConfig(), rpm)
    assert (model.max_lyapunov > 0) == (verdict == "chaotic")
    r = analyse(midspan_record(rpm), 1 / 200)
    assert r.details["channels"] == 2
    assert r.verdict == verdict, r.reasons
    if verdict == "regular":
        assert abs(r.max_lyapunov) < 0.05
    else:
        assert r.max_lyapunov_range[0] > 0
