"""The data path front end: one measured series in, lambda_max, K, surrogate rank and a verdict out."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy import signal
from scipy.spatial import cKDTree

from .. import regimes
from ..values import json_safe
from . import cycles, divergence, embedding, jacobian, surrogates, zero_one

#: lambda * T_mean (nats per mean period) below this is "no exponential divergence" (regular).
LAMBDA_REGULAR = 0.05
#: ... and above this (with a scaling region) is a clear positive exponent.
LAMBDA_CHAOTIC = 0.1
#: Nonlinear prediction gain over the surrogates that counts as determinism (with rank 0).
GAIN_MIN = 0.1
#: 0-1 test thresholds: K above K_CHAOTIC supports chaos, below K_REGULAR supports regular motion.
K_CHAOTIC = 0.5
K_REGULAR = 0.3
#: Filter transients trimmed after decimation, in periods of the cut-off frequency.
EDGE_PERIODS = 4
#: Fewer samples than this (as given) are too short for any verdict.
MIN_SAMPLES = 500
#: Fewer mean periods than this are too short for a verdict (the benchmark's smallest trusted length).
MIN_PERIODS = 20
#: A series with at least this many analysis samples per mean period is a sampled flow: there the
#: local-Jacobian estimate of lambda is tried beside the divergence slope (maps and series sampled
#: near their period give it too few samples per nonlinear time scale).
FLOW_SAMPLES_PER_PERIOD = 8.0
#: On a map (fewer analysis samples per mean period than that) the divergence curves' scaling
#: region starts after this many steps: over the first one the pairs' separation turns into the
#: unstable direction, and the curves rise 0.15-0.3 nats per step less than lambda there (Henon,
#: Lozi, Ikeda, seeds 0-1, bench/data_chaos.py series), at lambda within noise after it (Kantz &
#: Schreiber 2004, Sec. 5.3: fit after the initial alignment).  Over seeds 0-2 this moved the
#: maps' lambda errors at 2000 iterations from -16.0 / -15.5 % to -14.1 / -12.4 % (Ikeda) and
#: Lozi's from -6.4 .. -1.9 % to -5.2 .. -0.1 %; Henon's (biased high) moved by at most +2 %.
MAP_ALIGNMENT_STEPS = 1
#: The Jacobian estimate replaces the divergence slope when their ratio lies in this band: the
#: median divergence slope of a flow is biased low by 10-36 % (Rossler, Ueda on every record of
#: bench/data_chaos.py), so a right lambda lies up to 1 / 0.64 = 1.56 times above it, and high by
#: up to ~40 % on records of 50 periods; outside it one of them is off for another reason
#: (spurious exponents of the fit, a curve without a clean region) and the divergence slope, the
#: verdict's own, stays.
JACOBIAN_AGREEMENT = (0.7, 1.6)
#: The full Jacobian is fitted only from this many analysis samples per mean period:
#: on coarser records the map over a step is far from linear over a neighbourhood (Lorenz at
#: 10 per period: +95 .. +110 %, the companion form +25 .. +35 %).
FULL_JACOBIAN_SAMPLES_PER_PERIOD = 20
#: A local-Jacobian lambda that one more delay coordinate divides by at least this much came from
#: false neighbours (the embedding folds the attractor onto itself and the fits span the fold),
#: and the fit in one more coordinate is taken: Cao's m was 4 on one Ueda record (seed 2, 200
#: periods at 400 per period), where the fits gave +94 / +164 % and at m = 5 -19 / -7 %.  Without
#: false neighbours the ratio lies in 0.64-1.53 over 3 seeds x 4 flows x 6 records; across Ueda's
#: fold (m = 4 -> 5) in 2.1-2.5 over 5 seeds.
FALSE_NEIGHBOUR_DROP = 1.75
#: ... going up by at most this many coordinates (Ueda's x in 3: +880 %, 4: +160 %, 5: -7 %).
UNFOLD_COORDINATES = 3
#: lambda of a chaotic verdict is "rough" when its expanded uncertainty (COVERAGE_FACTOR x the
#: combined standard uncertainty, relative, :func:`_expanded_uncertainty`) exceeds this -- the 15 %
#: the benchmark asks for: such a figure cannot claim it.  The verdict stands and the reason is
#: added.  Held to one standard error instead (until this release), 3 of 20 Ueda records of 200
#: periods out of sample (seeds 3-12) were more than 15 % off and not rough (-15, -21, -24 %), and
#: a Rossler one (-35 %); held to U, none of 120 Ueda, Rossler, Lorenz and Chua records of 200 and
#: 1000 periods was.  U exceeds 15 % on 15 of 20 Ueda and 17 of 20 Rossler records of 200
#: periods, where a record's own lambda spreads 8.5 / 6 % (one standard deviation, from the
#: equations), on 1 of their 20 of 1000 periods.  A small U does not make lambda right: the
#: estimators' biases (Chua at 50 periods, Lorenz at 10 samples per period) do not show in it.
LAMBDA_UNCERTAINTY_MAX = 0.15
#: The coverage factor of the expanded uncertainty: 2, about 95 % of a normal error (GUM,
#: JCGM 100:2008, 6.2-6.3).
COVERAGE_FACTOR = 2.0
#: The shortest record whose lambda is trusted to 15 %, in mean periods (as measured here: the
#: benchmark's 200-period records measure 167-217, its 50-period ones 44-53).  From the equations
#: (``python bench/data_chaos.py --spread``) a record's own finite-time lambda lies within 15 % of
#: the asymptotic one on 86 % of Ueda and 94 % of Rossler records at 150 periods (one standard
#: deviation 10.4 / 7.3 %; Lorenz and Chua 100 %), but on 65 / 72 % at 50.  Shorter records keep
#: their verdict; their lambda is reported "rough" with its standard error.
TRUSTED_PERIODS = 150
#: A map's (fewer than FLOW_SAMPLES_PER_PERIOD analysis samples per mean period) lambda is trusted
#: to 15 % from this many samples instead: its median "period" of 2-4 samples is no time scale of
#: the dynamics, so TRUSTED_PERIODS admitted Henon and Lozi at 500 iterations (190-220 "periods")
#: but not Ikeda or the logistic map (117-137).  In the benchmark at 500 iterations 3 of 12 map
#: records were more than 15 % off (Lozi -17 %, Ikeda -17 / -16 %, seeds 0-2), at 2000 none (the
#: largest -14 %), so the length measured to hold is the one required.
TRUSTED_MAP_SAMPLES = 2000
#: ... and the coarsest sampling of a flow (>= FLOW_SAMPLES_PER_PERIOD analysis samples per period)
#: it trusts, in samples per mean period: at 10 the local-Jacobian lambda of Lorenz is +28 / +35 %
#: at seeds 0 / 1 (bench/data_chaos.py; fewer neighbours per fit make it worse, so it is not the
#: neighbourhood's size), at 40-400 the flows' errors are those of 1000 periods at 40.  Maps (a
#: sample per iteration) have no finer sampling and are not held to it.
TRUSTED_SAMPLES_PER_PERIOD = 20


#: The analysis resolves the fast band too: at least FAST_BAND_SAMPLES samples per cycle of the
#: frequency below which FAST_BAND_SHARE of the power lies.  Chua's circuit has its median
#: frequency at the lobe switching and 90 % of its power below 6.4 times it: at 32 samples per
#: median period its spiral has 5 per turn, the delay-map fits fail (lambda -10 .. -55 %, and
#: -40 .. +25 % over seeds at 40 given) and the divergence slopes are 22-25 % low; at 64 both are
#: within 4-20 % (bench/data_chaos.py).  Lorenz (2.9), Rossler (1.05), Ueda (2.4) stay at 32.
FAST_BAND_SHARE = 0.9
FAST_BAND_SAMPLES = 10.0
#: Only a record whose spectrum ends well below its Nyquist frequency (BAND_EDGE_SHARE of the power
#: below BAND_EDGE_NYQUIST of it) is held to that, and interpolated (band-limited) if coarser; with
#: broadband sensor noise the decimation's low-pass to the settings' rate stays.  Interpolation
#: adds no information (lambda's trust is judged on the rate as given) but gives the fits and the
#: divergence curves the points the fast band needs; an aliased record (maps, white noise, Lorenz
#: at 10 per period) is left as it is.
BAND_EDGE_SHARE = 0.99
BAND_EDGE_NYQUIST = 0.8


#: details["lambda_method"] of a lambda from the local Jacobians (else "divergence").
JACOBIANS = "local Jacobians"


@dataclass(frozen=True)
class DataChaosSettings:
    """How a measured series is analysed (defaults are what the tests and the bench use)."""

    samples_per_period: float = 32.0   # the analysis rate: samples per mean period after decimation
    min_points: int = 4000             # never decimate below this many samples
    max_points: int = 20000            # embedding stages use the latest this many analysis samples
    max_dimension: int = 10            # Cao: largest total dimension tried (all channels)
    n_ref: int = 1000                  # reference points of Cao / Rosenstein / Kantz
    horizon_periods: float = 40.0      # divergence followed this many median periods (weak chaos,
                                       # lambda T ~ 0.1, needs ~40 to grow from noise to attractor size)
    kantz_radii: tuple[float, ...] = (0.5, 1.0, 2.0)   # x the median nearest-neighbour distance
    n_surrogates: int = 19
    surrogate_length: int = 4096
    zero_one_samples_per_period: float = 6.0
    zero_one_max_points: int = 5000
    seed: int = 0

    def __post_init__(self) -> None:
        checks = {"samples_per_period": self.samples_per_period >= 4, "min_points": self.min_points >= 100, "max_points": self.max_points >= self.min_points,
                  "max_dimension": self.max_dimension >= 2, "n_ref": self.n_ref >= 50,
                  "n_surrogates": self.n_surrogates >= 1, "surrogate_length": self.surrogate_length >= 256,
                  "zero_one_samples_per_period": 2 <= self.zero_one_samples_per_period <= 20,
                  "zero_one_max_points": self.zero_one_max_points >= 200}
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"{name}: invalid value {getattr(self, name)!r}")
        if not self.kantz_radii or min(self.kantz_radii) <= 0:
            raise ValueError(f"kantz_radii: need positive factors, got {self.kantz_radii!r}")


@dataclass
class DataChaosResult:
    max_lyapunov: float                     # 1/s
    max_lyapunov_range: tuple[float, float]
    delay_s: float
    embedding_dimension: int                # total (delay coordinates x channels)
    zero_one_K: float
    surrogate_rank: int
    verdict: str
    reasons: list[str]
    details: dict = field(default_factory=dict)
    curves: list = field(default_factory=list)               # DivergenceCurve
    zero_one: zero_one.ZeroOneResult | None = None

    @property
    def regime(self) -> str:
        """The verdict with the regular one's detail: "limit cycle" when the cycles repeat."""
        return self.details.get("regime", self.verdict)

    def summary(self) -> dict:
        out = {k: getattr(self, k) for k in ("max_lyapunov", "delay_s", "embedding_dimension", "zero_one_K",
                                              "surrogate_rank", "verdict", "regime", "reasons")}
        out["max_lyapunov_range"] = list(self.max_lyapunov_range)
        out.update(self.details)
        out["curves"] = [c.brief() for c in self.curves]
        return json_safe(out)


def power_quantiles(x: np.ndarray, dt: float, shares=(0.5, FAST_BAND_SHARE, BAND_EDGE_SHARE)) -> tuple[float, ...]:
    """The frequencies [Hz] below which ``shares`` of the power of a scalar series lie.  The
    median one's period sets the Theiler window and the decimation; unlike the spectral peak it
    is not fooled by the low-frequency end of 1/f noise or the lobe switching of Lorenz, unlike
    the mean it hardly moves when broadband sensor noise is added."""
    f, pxx = signal.welch(x - x.mean(), fs=1.0 / dt, nperseg=min(len(x), 4096))
    cum = np.cumsum(pxx)
    return tuple(float(max(f[min(len(f) - 1, np.searchsorted(cum, q * cum[-1]))], f[1])) for q in shares)


def upsampled(x: np.ndarray, dt: float, factor: int) -> tuple[np.ndarray, float]:
    """Band-limited interpolation ``factor`` times finer (polyphase FIR, scipy.signal.resample_poly):
    exact for a series whose spectrum lies below its Nyquist frequency, which the caller checks."""
    if factor <= 1:
        return x, dt
    return signal.resample_poly(x, factor, 1, axis=0), dt / factor


def decimate(x: np.ndarray, dt: float, band_step: float, step: int) -> tuple[np.ndarray, float]:
    """Zero-phase low-pass at 0.8 of the Nyquist frequency of a ``band_step`` times slower rate
    (sensor noise above the dynamics' band goes), then every ``step``-th sample (step <=
    band_step: short records keep more points than the band needs); the filter's start-up and
    run-out (EDGE_PERIODS cut-off periods) are trimmed at both ends."""
    if band_step < 1.5:
        return x, dt
    sos = signal.butter(6, 0.8 / band_step, output="sos")
    edge = int(EDGE_PERIODS * band_step / 0.4)
    return signal.sosfiltfilt(sos, x, axis=0)[edge:len(x) - edge:step], dt * step


def analyse(series, dt: float, settings: DataChaosSettings = DataChaosSettings()) -> DataChaosResult:
    """lambda_max (Rosenstein and Kantz), the 0-1 test, the surrogate test, the cycle statistics
    and the verdict of a series ``(n,)`` or ``(n, channels)`` sampled every ``dt`` seconds.  A
    series too short or too coarse for a verdict gives "undetermined" with the reason."""
    wall0 = time.perf_counter()
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: must be a positive sample interval in seconds, got {dt!r}")
    given = np.asarray(series, dtype=float)
    raw = embedding.as_channels(given)
    scale = float(np.std(given.reshape(len(given), -1)[:, 0]))
    if len(raw) < MIN_SAMPLES:
        return _too_short(f"too short: {len(raw)} samples, a verdict needs >= {MIN_SAMPLES}", {"n_samples": len(raw)})
    quantiles = power_quantiles(raw[:, 0], dt)
    f_mean = quantiles[0]
    short = _length_check(len(raw), f_mean * dt)
    if short:
        return _too_short(short, {"n_samples": len(raw), "mean_period_s": 1.0 / f_mean})
    given_period = 1.0 / (f_mean * dt)                        # mean period as recorded [samples]
    fine, dtf, rate = _resolving_fast_band(raw, dt, quantiles, settings.samples_per_period)
    band_step = 1.0 / (f_mean * dtf * rate)
    step = int(max(1, min(band_step, len(fine) / settings.min_points)))
    xd, dta = decimate(fine, dtf, band_step, step)
    cyc = cycles.cycle_statistics(xd[:, 0])
    x = embedding.as_channels(xd[-settings.max_points:])
    period = 1.0 / (f_mean * dta)                              # mean period [analysis samples]
    delays = tuple(embedding.first_minimum_delay(x[:, c], int(4 * period) + 10)[0] for c in range(x.shape[1]))
    theiler = int(min(max(max(delays), round(period)), len(x) // 20))
    cao = embedding.cao(x, delays, max(3, settings.max_dimension // x.shape[1]), theiler, settings.n_ref)
    m = max(2, cao.dimension)
    horizon = int(min(len(x) // 5, max(20, settings.horizon_periods * period)))
    curves = _divergence_curves(x, dta, delays, m, theiler, horizon, settings, period)
    lam_div, lam_range, region = _combine_slopes(curves, m)
    consensus = _divergence_consensus(curves)
    against = consensus[0] if np.isfinite(consensus[0]) else lam_div     # what the fits are held to
    fits = _jacobian_fits(against, x, dta, delays, m, theiler, period >= FULL_JACOBIAN_SAMPLES_PER_PERIOD)
    nan2 = (float("nan"), float("nan"))
    lam_jac, lam_jac_error = fits.get("lambda", nan2)
    lam, lam_method = _refined_lambda(lam_div, against, lam_jac, period)
    spread = lam_jac_error / lam_jac
    uncertainty = _expanded_uncertainty(fits, None if lam_method == JACOBIANS else consensus[1] / lam)
    periods = len(raw) * f_mean * dt
    sur = surrogates.surrogate_test(x[:, 0], delays[0], min(m, 6), max(1, delays[0]), settings.n_surrogates,
                                    settings.seed, settings.surrogate_length)
    phi, zstep = zero_one.band_limited(raw[:, 0], dt, f_mean, settings.zero_one_samples_per_period)
    phi = phi[:settings.zero_one_max_points]
    zo = zero_one.zero_one_test(phi, seed=settings.seed, step=zstep) if len(phi) >= zero_one.MIN_POINTS else None
    k = zo.k if zo else float("nan")
    t_mean = 1.0 / f_mean
    region = _exponential(region, lam_method, curves)
    verdict, reasons = decide(Evidence(lam_div * t_mean, lam_range[0] * t_mean, region, cao, sur, k, cyc, len(phi)))
    regions = (sum(c.has_region for c in curves), len(curves))
    coarse = given_period if _coarse_flow(period, given_period) else None
    map_samples = len(raw) if period < FLOW_SAMPLES_PER_PERIOD else None
    rough_reasons = _rough_reasons(uncertainty, periods, coarse, regions, map_samples) if verdict == regimes.CHAOTIC else []
    reasons += rough_reasons
    rough = bool(rough_reasons)
    details = {"mean_period_s": t_mean, "analysis_dt_s": dta, "delays_s": [d * dta for d in delays],
               "channels": x.shape[1], "dimension_per_channel": m, "theiler_s": theiler * dta,
               "lambda_method": lam_method, "lambda_divergence": lam_div,
               "lambda_spread": spread, "lambda_uncertainty": uncertainty, "lambda_rough": rough,
               "lambda_jacobian": lam_jac, "lambda_jacobian_error": lam_jac_error,
               "lambda_jacobian_companion": fits.get("companion", nan2)[0],
               "lambda_jacobian_full": fits.get("full", nan2)[0],
               "lambda_divergence_median": consensus[0], "lambda_divergence_error": consensus[1],
               "lambda_trusted_record": _long_enough(periods, map_samples) and coarse is None,
               "upsampled": dta < dt,
               "cao_e1": cao.e1.tolist(), "cao_e2": cao.e2.tolist(), "cao_e2_deviation": cao.e2_deviation,
               "cao_stochastic": cao.stochastic, "scaling_region": region,
               "prediction_error": sur.error, "surrogate_errors": sur.surrogate_errors.tolist(),
               "prediction_gain": sur.gain, "zero_one_step": zstep, "zero_one_points": len(phi),
               "cycles": None if cyc is None else cyc.brief(dta, scale),
               "regime": regimes.data_regime(verdict, cyc is not None and cyc.limit_cycle),
               "n_samples": len(raw), "wall_time_s": time.perf_counter() - wall0}
    if details["regime"] == regimes.LIMIT_CYCLE:
        details["limit_cycle"] = details["cycles"]
    for value in (lam, details["lambda_jacobian"] if rough else lam):   # a rough lambda spans both estimators
        if np.isfinite(value):
            lam_range = (min(lam_range[0], value), max(lam_range[1], value))
    return DataChaosResult(lam, lam_range, delays[0] * dta, m * x.shape[1], k, sur.rank, verdict, reasons,
                           details, curves, zo)


def _length_check(n: int, periods_per_sample: float) -> str | None:
    """The reason a series of ``n`` samples at ``1 / periods_per_sample`` samples per mean period
    is too short for a verdict (None if it is not)."""
    periods = n * periods_per_sample
    if periods < MIN_PERIODS:
        return f"too short: {periods:.1f} mean periods, a verdict needs >= {MIN_PERIODS}"
    return None


def _too_short(reason: str, details: dict) -> DataChaosResult:
    nan = float("nan")
    return DataChaosResult(nan, (nan, nan), nan, 0, nan, -1, regimes.UNDETERMINED, [reason],
                           dict(details, regime=regimes.UNDETERMINED))


def _divergence_curves(x, dt, delays, m, theiler, horizon, settings, period) -> list:
    """Rosenstein at m - 1, m, m + 1 and Kantz at m (``period``: the mean period in samples, a
    map's regions start after MAP_ALIGNMENT_STEPS), over ``horizon`` samples -- or, when the
    curve at m saturates within an eighth of it (strong chaos on the median period's scale,
    e.g. Chua's circuit, whose median period is its lobe switching), over four times its
    saturation time, so the rise is resolved by the curve's points."""
    rng = np.random.default_rng(settings.seed)
    start = MAP_ALIGNMENT_STEPS * dt if period < FLOW_SAMPLES_PER_PERIOD else 0.0
    y = embedding.embed(x, delays, m)
    t, s = divergence.rosenstein(y, dt, theiler, horizon, settings.n_ref)
    t_sat = divergence.saturation_time(t, s)
    if t_sat < t[-1] / 8:
        horizon = max(20, int(4 * t_sat / dt))
    curves = []
    for dim in sorted({max(2, m - 1), m, m + 1}):
        y = embedding.embed(x, delays, dim)
        size = divergence.log_typical_distance(y, rng)
        tree = cKDTree(y[:len(y) - horizon])
        t, s = divergence.rosenstein(y, dt, theiler, horizon, settings.n_ref, tree=tree)
        curves.append(divergence.fitted("rosenstein", dim, None, t, s, size, start))
        if dim == m:
            base = max(np.exp(s[0]), 1e-3)             # geometric mean nearest-neighbour distance
            radii = [f * base for f in settings.kantz_radii]
            t, ks = divergence.kantz(y, dt, theiler, horizon, np.array(radii), settings.n_ref, tree=tree)
            curves += [divergence.fitted("kantz", dim, float(r), t, s, size, start) for r, s in zip(radii, ks)]
    return curves


def _combine_slopes(curves, m) -> tuple[float, tuple[float, float], bool]:
    """lambda = the slope of the curve whose scaling region spans the most e-folds (the
    smallest initial separation with a clean linear part: the small-neighbourhood limit Kantz &
    Schreiber, "Nonlinear Time Series Analysis", 2004, Sec. 5.3, recommend; the median over
    the embedding dimensions was 20-25 % low on Rossler and Lozi in the benchmark), the range is
    min..max over every curve (dimensions and Kantz radii); only curves with a scaling region
    count, unless none has one.  ``region``: at least half of all the curves (dimensions and
    radii) have one -- a single curve's fit is too fragile a vote for weak chaos."""
    usable = [c for c in curves if c.has_region and np.isfinite(c.slope)]
    slopes = [c.slope for c in usable] or [c.slope for c in curves if np.isfinite(c.slope)]
    if not slopes:
        return float("nan"), (float("nan"), float("nan")), False
    if usable:
        lam = max(usable, key=lambda c: c.slope * (c.region[1] - c.region[0])).slope
    else:
        lam = float(np.median([c.slope for c in curves if c.method == "rosenstein" and np.isfinite(c.slope)] or slopes))
    region = 2 * sum(c.has_region for c in curves) >= len(curves)
    return float(lam), (float(np.min(slopes)), float(np.max(slopes))), region


def _exponential(region: bool, lam_method: str, curves) -> bool:
    """Whether the divergence is exponential: scaling regions in at least half the curves
    (``region``), or in one whose slope an independent estimator confirms -- lambda came from
    the local Jacobians, which agree with the divergence slopes within JACOBIAN_AGREEMENT.  One
    curve's fit is too fragile a vote for weak chaos; a fit confirmed by the tangent vector of
    the fitted map is not.  (Chua's circuit: its divergence curves bend over from the start, so
    at 3 % linearity 1-2 of 6 find a region; the benchmark's calls were undetermined.)"""
    return region or (lam_method == JACOBIANS and any(c.has_region for c in curves))


def _jacobian_fits(against, x, dt, delays, m, theiler, fine_flow: bool) -> dict[str, tuple[float, float]]:
    """{"companion", "full", "lambda"}: (lambda [1/s], its standard error) of the local-Jacobian
    fits that give a positive lambda (``m`` coordinates per channel, ``delays`` per channel).

    "companion" (one channel, or not ``fine_flow``: channel 0 alone): the delay map's companion
    form in M - 1 and M coordinates (M = m x channels), the smaller lambda: on long records both
    ways that fit goes wrong overestimate -- spurious exponents in more coordinates than the
    dynamics needs, false neighbours in fewer -- and Cao's m is one more than needed on some
    records (Lorenz at 100-400 samples per period: m = 4, where 3 gives lambda within 6 %).
    "full" (``fine_flow``: FULL_JACOBIAN_SAMPLES_PER_PERIOD): the full Jacobian of the map over
    half a delay, in the embedding of every channel.  A fit above the agreement band around
    ``against`` (the divergence slope [1/s] the fits are held against, :func:`_refined_lambda`)
    is checked for false neighbours, :func:`_unfolded`.  "lambda": the mean of those
    there are (jacobian's docstring: their errors differ in source; over 4 seeds x 4 flows x 4
    trusted records the largest error is 21 % for the companion form alone, 17 % for the full
    one, 16 % for the mean).  On several channels the companion form of channel 0 alone is
    over-embedded (Lorenz x, y: +84 %) and only the full fit is made.
    Only a positive divergence slope is fitted: whether the divergence is exponential is the
    curves' call, not the fit's."""
    if not (np.isfinite(against) and against > 0):
        return {}
    ceiling = JACOBIAN_AGREEMENT[1] * against
    out = {}
    if x.shape[1] == 1 or not fine_flow:
        big = m * x.shape[1]
        companion = lambda dim: jacobian.local_jacobian_growth(x[:, 0], delays[0], dim, dt, theiler)
        best = _positive([companion(dim) for dim in sorted({max(2, big - 1), big})])[:1]
        out.update(("companion", _unfolded(f, companion, big, ceiling)) for f in best)
    if fine_flow:
        full = lambda dim: jacobian.full_jacobian_growth(x, delays, dim, dt, theiler)
        out.update(("full", _unfolded(f, full, m, ceiling)) for f in _positive([full(m)]))
    if out:
        out["lambda"] = tuple(float(np.mean(v)) for v in zip(*out.values()))
    return out


def _expanded_uncertainty(fits: dict, divergence_spread: float | None = None) -> float:
    """COVERAGE_FACTOR x the combined standard uncertainty of lambda, relative to it (NaN
    without a fit): the standard error of the local growth rates' time average (the record's own
    finite-time spread and the fit's noise, whichever estimator reports lambda) and the
    estimator's own component.  For the fits' lambda (``divergence_spread`` None) that is half
    their difference: lambda is their mean, and each has a bias of its own (jacobian's
    docstring) that no time average shows.  For a divergence slope it is ``divergence_spread``,
    the slopes' standard deviation over embeddings and radii relative to lambda (a slope that
    holds for a range of both is the exponent: Kantz 1994; NaN, fewer than two regions: none,
    that is a rough reason of its own) -- the Ikeda map at 2000 iterations, seed 3: one curve
    +18.6 %, the median -5.3 %, U 19 %."""
    lam, error = fits.get("lambda", (float("nan"), float("nan")))
    if divergence_spread is None:
        both = [fits[name][0] for name in ("companion", "full") if name in fits]
        method = abs(both[0] - both[1]) / 2 / lam if len(both) == 2 else 0.0
    else:
        method = divergence_spread if np.isfinite(divergence_spread) else 0.0
    return float(COVERAGE_FACTOR * np.hypot(error / lam, method))


def _grows(fit) -> bool:
    """Whether a fit (lambda, error) has a positive lambda."""
    return bool(np.isfinite(fit[0]) and fit[0] > 0)


def _positive(fits):
    """The fits (lambda, error) with a positive lambda, smallest first."""
    return sorted(f for f in fits if _grows(f))


def _unfolded(fit, fit_in, dim: int, ceiling: float):
    """``fit`` (made in ``dim`` coordinates), or, while its lambda is above ``ceiling`` [1/s], the
    fit ``fit_in(d)`` in d = dim + 1, dim + 2, ... for as long as each divides the last one's
    lambda by FALSE_NEIGHBOUR_DROP or more: each extra coordinate unfolded false neighbours.  At
    most UNFOLD_COORDINATES more.  (A fit within the band is not re-made: across 3 seeds x 4
    flows x 6 records none that was would have changed, and a fit costs ~10 % of an analysis.)"""
    for more in range(dim + 1, dim + 1 + UNFOLD_COORDINATES):
        if fit[0] <= ceiling:
            break
        next_fit = fit_in(more)
        if not (_grows(next_fit) and fit[0] >= FALSE_NEIGHBOUR_DROP * next_fit[0]):
            break
        fit = next_fit
    return fit


def _refined_lambda(lam_div, against, lam_jac, period) -> tuple[float, str]:
    """(lambda [1/s], the method it came from): the local-Jacobian estimate ``lam_jac`` of a
    sampled flow (``period`` >= FLOW_SAMPLES_PER_PERIOD analysis samples) where it agrees with
    the divergence slopes within JACOBIAN_AGREEMENT, else the divergence slope ``lam_div``.
    ``against``: the median slope over embeddings and radii where there is one, else ``lam_div``
    -- the single curve ``lam_div`` comes from may be the one off (Ueda at 200 periods, seed 1:
    the smallest Kantz radius 46 % low, the other curves 21-35 %)."""
    low, high = JACOBIAN_AGREEMENT
    if np.isfinite(lam_jac) and period >= FLOW_SAMPLES_PER_PERIOD and low <= lam_jac / against <= high:
        return lam_jac, JACOBIANS
    return lam_div, "divergence"


def _divergence_consensus(curves) -> tuple[float, float]:
    """(median, standard deviation) [1/s] of the slopes of the curves with a scaling region over
    the embeddings and Kantz radii: a slope that holds for a range of both is the exponent
    (Kantz 1994), their spread is its uncertainty.  NaN where fewer than two curves have one."""
    slopes = [c.slope for c in curves if c.has_region and np.isfinite(c.slope)]
    if len(slopes) < 2:
        return float("nan"), float("nan")
    return float(np.median(slopes)), float(np.std(slopes, ddof=1))


def _resolving_fast_band(raw: np.ndarray, dt: float, quantiles: tuple[float, float, float],
                         samples_per_period: float) -> tuple[np.ndarray, float, float]:
    """(series, dt [s], analysis samples per median period): on a record whose spectrum ends
    below BAND_EDGE_NYQUIST of its Nyquist frequency the analysis rate resolves the fast band as
    well as the median period (FAST_BAND_SAMPLES per cycle of the FAST_BAND_SHARE power
    frequency), interpolated to it if the record is coarser.  Any other record (broadband sensor
    noise, an aliased record, a map) keeps the settings' rate ``samples_per_period``: there the
    decimation's low-pass is what removes the noise.  ``quantiles``: power_quantiles [Hz]."""
    f_mean, f_fast, f_edge = quantiles
    if f_edge * dt > 0.5 * BAND_EDGE_NYQUIST:
        return raw, dt, samples_per_period
    rate = max(samples_per_period, FAST_BAND_SAMPLES * f_fast / f_mean)
    return (*upsampled(raw, dt, int(np.ceil(rate * f_mean * dt))), rate)


def _coarse_flow(period: float, given_period: float) -> bool:
    """A sampled flow (>= FLOW_SAMPLES_PER_PERIOD analysis samples per mean period) recorded with
    fewer than TRUSTED_SAMPLES_PER_PERIOD: lambda is not trusted to 15 % (interpolation does
    not restore what the record did not sample)."""
    return period >= FLOW_SAMPLES_PER_PERIOD and given_period < TRUSTED_SAMPLES_PER_PERIOD


def _long_enough(periods: float, map_samples: int | None) -> bool:
    """Whether the record is long enough for lambda to 15 %: TRUSTED_PERIODS mean periods, or
    for a map (``map_samples``: its sample count; None for a flow) TRUSTED_MAP_SAMPLES samples."""
    return periods >= TRUSTED_PERIODS if map_samples is None else map_samples >= TRUSTED_MAP_SAMPLES


def _rough_reasons(uncertainty: float, periods: float, coarse: float | None, regions: tuple[int, int],
                   map_samples: int | None = None) -> list[str]:
    """Why the lambda of a chaotic verdict cannot claim 15 % (none: it can, as far as the data
    show).  ``uncertainty``: its expanded uncertainty, relative (:func:`_expanded_uncertainty`);
    ``regions``: (curves with a scaling region, curves) -- a slope found on one curve only is not
    confirmed over embeddings and radii (Kantz 1994), whatever the verdict made of it;
    ``map_samples``: see :func:`_long_enough`."""
    out = []
    error = f"+-{100 * uncertainty:.0f} %" if np.isfinite(uncertainty) else "unknown"
    if not uncertainty <= LAMBDA_UNCERTAINTY_MAX:
        what = error if np.isfinite(uncertainty) else "unknown (no local-Jacobian fit)"
        out.append(f"lambda rough: uncertainty {what} (95 %: the local growth rates' standard error and the estimator's "
                   f"spread) over {periods:.0f} mean periods (> {100 * LAMBDA_UNCERTAINTY_MAX:.0f} %): lambda "
                   f"within 15 % needs a longer record")
    if not _long_enough(periods, map_samples):
        out.append(f"lambda rough: record shorter than {TRUSTED_PERIODS} mean periods ({periods:.0f}): there a "
                   f"record's own lambda can lie more than 15 % from the asymptotic one; uncertainty {error}"
                   if map_samples is None else
                   f"lambda rough: a map's record shorter than {TRUSTED_MAP_SAMPLES} samples ({map_samples}): "
                   f"there the divergence slopes were up to 17 % off; uncertainty {error}")
    if coarse is not None:
        out.append(f"lambda rough: {coarse:.0f} samples per mean period, lambda of a flow needs >= "
                   f"{TRUSTED_SAMPLES_PER_PERIOD}")
    if regions[0] < 2:
        out.append(f"lambda rough: {regions[0]} of {regions[1]} divergence curves have a scaling region, the slope "
                   f"is not confirmed over embeddings and radii")
    return out


@dataclass(frozen=True)
class Evidence:
    """What the verdict is decided from (lambda per mean period: nats per cycle)."""

    lam_per_period: float
    lam_low_per_period: float
    region: bool                                  # exponential divergence (_exponential)
    cao: embedding.CaoResult
    sur: surrogates.SurrogateResult
    k: float                                      # 0-1 test (NaN: too few decimated samples)
    cycles: cycles.CycleStatistics | None
    zero_one_points: int


def decide(e: Evidence) -> tuple[str, list[str]]:
    """The verdict (see the package docstring for the rule) and the reasons behind it."""
    sur, cao, cyc = e.sur, e.cao, e.cycles
    deterministic = sur.significant and sur.gain >= GAIN_MIN
    limit_cycle = cyc is not None and cyc.limit_cycle
    reasons = [f"surrogates: data predicted better than {len(sur.surrogate_errors) - sur.rank} of "
               f"{len(sur.surrogate_errors)}, gain {sur.gain:.2f} -> "
               + ("nonlinear determinism" if deterministic else "consistent with linear noise"),
               f"Cao: max |E2 - 1| = {cao.e2_deviation:.2f} -> " + ("stochastic" if cao.stochastic else "deterministic"),
               f"lambda_max x median period = {e.lam_per_period:.3f}"
               + (" over a scaling region" if e.region else " (no scaling region)"),
               f"0-1 test K = {e.k:.2f}" if np.isfinite(e.k) else
               f"0-1 test not run: {e.zero_one_points} decimated samples (needs >= {zero_one.MIN_POINTS})",
               _cycle_reason(cyc)]
    k_regular = e.k < K_REGULAR if np.isfinite(e.k) else True
    if limit_cycle or (e.lam_per_period < LAMBDA_REGULAR and k_regular):
        return regimes.REGULAR, reasons
    if not sur.significant and (cao.stochastic or not e.region):
        return regimes.NOISE, reasons
    positive = e.region and e.lam_low_per_period > 0 and e.lam_per_period >= LAMBDA_CHAOTIC
    wander = cyc is None or cyc.variation > cycles.LIMIT_CYCLE_VARIATION
    votes = sum([deterministic, not cao.stochastic, positive, e.k > K_CHAOTIC, wander])
    if deterministic and positive and votes >= 3:
        return regimes.CHAOTIC, reasons
    return regimes.UNDETERMINED, reasons


def _cycle_reason(cyc: cycles.CycleStatistics | None) -> str:
    if cyc is None:
        return f"cycles: fewer than {cycles.MIN_CYCLES} mean crossings"
    what = "one limit cycle under noise" if cyc.limit_cycle else \
        ("deterministic return map" if cyc.return_map_error < cycles.RETURN_MAP_DETERMINISTIC else "cycles wander")
    return (f"cycles: {cyc.n_cycles}, cycle-to-cycle variation {cyc.variation:.1f} % (period {cyc.period_variation:.1f} %, "
            f"amplitude {cyc.amplitude_variation:.1f} %), return-map error {cyc.return_map_error:.2f} -> {what}")
