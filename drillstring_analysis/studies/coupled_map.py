"""Coupled behaviour at the field preset (issue 20, item 5): a regime map over WOB x rpm, the
bit speed and torque of a stick-slip cycle, and lambda_max over rpm at a fixed WOB.

Each map point is one run of :class:`~drillstring_sim.integration.coupled_kernel.CoupledKernel`
from start-up (string untwisted, bit at rest, collar on the axis): ``settle_s`` of transient
discarded, then ``window_s`` sampled every ``sample_dt_s``.  Its regime word, by the first rule
that holds (the rule is reported with the word):

1. ``stick-slip`` -- the bit sticks at least once in the window (a located stick event) or the
   stick-slip severity (:func:`drillstring_analysis.drillstring.stick_slip.severity`, SSI) of
   the bit speed is >= ``ssi_threshold`` (0.8, the stick-slip flag's on-threshold);
2. ``chaotic`` -- a twin run from the settled state with the lateral displacement kicked by
   ``twin_kick`` (relative) ends ``chaos_growth`` times further from the first run than the kick
   (at the midspan, over the window): a finite-time exponent above ln(growth) / window_s.  This
   is the cheap test (one extra run); the estimator's lambda_max with its interval is the
   separate :func:`lyapunov_over_rpm`;
3. ``backward whirl`` / ``forward whirl`` -- the lower stabilizer is in wall contact for at
   least ``contact_threshold`` of the window, and the whirl direction of the midspan orbit x+iy
   (:func:`drillstring_analysis.drillstring.whirl.whirl`) is backward / forward;
4. ``stable rotation`` -- otherwise (the bit turns, the collar orbits inside the clearance or
   its whirl has no dominant direction).

May import: numpy, drillstring_sim, drillstring_analysis (no ROS).
"""
from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass

import numpy as np

from drillstring_sim.dynamics.coupled_system import STUCK, CoupledSystem, reaction_torque
from drillstring_sim.integration.coupled_kernel import EVENT_BIT, CoupledKernel
from drillstring_sim.model.config import ModelConfig, bit_friction
from drillstring_sim.model.presets import field_string

from drillstring_analysis.drillstring.stick_slip import STICK_SLIP, StickSlipSettings, severity
from drillstring_analysis.drillstring.whirl import BACKWARD, BACKWARD_WHIRL, FORWARD, FORWARD_WHIRL, whirl

__all__ = ["MapSettings", "QUICK", "MapPoint", "CycleRecord", "LyapunovPoint", "CHAOTIC", "STABLE_ROTATION",
           "REGIMES", "field_config", "classify_point", "regime_map", "stick_slip_boundary", "stick_slip_cycle",
           "lyapunov_over_rpm", "map_table", "lyapunov_table"]

CHAOTIC, STABLE_ROTATION = "chaotic", "stable rotation"
#: The map's words in drawing order.
REGIMES = (STABLE_ROTATION, STICK_SLIP, FORWARD_WHIRL, BACKWARD_WHIRL, CHAOTIC)


@dataclass(frozen=True)
class MapSettings:
    wob_kn: tuple = (25.0, 50.0, 75.0, 100.0, 125.0, 150.0, 175.0, 200.0, 250.0)   # map rows [kN]
    rpm: tuple = (20.0, 30.0, 40.0, 50.0, 60.0, 80.0, 100.0, 120.0, 150.0)         # map columns
    settle_s: float = 90.0          # transient discarded from start-up [s] (a start-up stick-slip
                                    # at 150 kN, 40 rpm dies out only after about 80 s)
    window_s: float = 40.0          # span classified [s]
    sample_dt_s: float = 0.01       # [s]
    ssi_threshold: float = 0.8      # severity at or above which the point is stick-slip
    contact_threshold: float = 0.5  # lower-stabilizer contact fraction that makes a whirl
    twin_kick: float = 1e-9         # relative kick of the twin run's lateral displacement
    start_kick: float = 0.0         # added to the first lateral modal coordinate at start-up (other starts)
    chaos_growth: float = 1e4       # twin separation growth over the window that makes "chaotic"
    cycle_wob_kn: float = 150.0     # the stick-slip cycle's operating point
    cycle_rpm: float = 20.0
    cycle_span_s: float = 60.0      # shown span of the cycle [s]
    lyap_wob_kn: float = 150.0      # lambda_max over rpm at this WOB [kN]
    lyap_rpm: tuple = (20.0, 30.0, 40.0, 60.0, 100.0, 150.0)
    lyap_settle_s: float = 90.0     # [s]
    lyap_intervals: int = 100       # >= 30: the estimator's interval needs them (MIN_CI_INTERVALS)
    lyap_interval_s: float = 2.0    # QR interval [s]
    workers: int = 2                # processes

    def __post_init__(self) -> None:
        for name in ("settle_s", "window_s", "sample_dt_s", "ssi_threshold", "contact_threshold", "twin_kick",
                     "chaos_growth", "cycle_span_s", "lyap_settle_s", "lyap_interval_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
        if not (len(self.wob_kn) and len(self.rpm) and min(self.wob_kn) >= 0 and min(self.rpm) > 0):
            raise ValueError("wob_kn, rpm: give at least one WOB >= 0 kN and one rpm > 0")
        if not (isinstance(self.workers, int) and self.workers >= 0):
            raise ValueError(f"workers: must be an integer >= 0, got {self.workers!r}")


#: The test-sized map: 3 x 3 points, a short settle and window, 2 lambda points (30 intervals of 1 s).
QUICK = MapSettings(wob_kn=(50.0, 150.0, 250.0), rpm=(20.0, 40.0, 100.0), settle_s=60.0, window_s=30.0,
                    cycle_span_s=40.0, lyap_rpm=(20.0, 100.0), lyap_settle_s=30.0, lyap_intervals=30,
                    lyap_interval_s=1.0)


@dataclass(frozen=True)
class MapPoint:
    wob_kn: float
    rpm: float
    regime: str
    rule: str                   # which rule gave the word (module docstring)
    ssi: float                  # stick-slip severity of the bit speed over the window
    stick_fraction: float
    sticks: int                 # located stick events in the window
    bit_min_rad_s: float
    bit_max_rad_s: float
    whirl_direction: str        # of the midspan orbit
    whirl_hz: float             # signed dominant whirl frequency [Hz]
    contact_fraction: float     # lower stabilizer's share of the window in wall contact
    twin_growth: float          # twin-run separation at the end over the kick (midspan)


def field_config(**changes) -> ModelConfig:
    """The field preset with the slip-velocity wall friction the coupled model needs."""
    return field_string(**{"friction_velocity": "slip", **changes})


def _system(cfg: ModelConfig, wob_kn: float, rpm: float) -> CoupledSystem:
    return CoupledSystem.from_config(cfg.replace(wob_n=1e3 * wob_kn), rpm)


def _settled(kernel: CoupledKernel, s: MapSettings) -> np.ndarray:
    """The state ``settle_s`` after start-up (kicked by ``start_kick``)."""
    z = kernel.system.initial_state()
    z[0] += s.start_kick
    return kernel.run(z, s.settle_s).z_end


def _midspan(system: CoupledSystem, z: np.ndarray) -> np.ndarray:
    """Midspan x, y [m] of states z (samples, size)."""
    return z[:, :system.n_modes] @ system.arrays.maps[0].T


def _severity_settings(span_s: float) -> StickSlipSettings:
    return StickSlipSettings(window_s=span_s, min_span_s=min(10.0, span_s))


def _stick_times(run) -> np.ndarray:
    """Times [s] of the located stick events of a run."""
    return run.event_t[(run.event_kind == EVENT_BIT) & (run.event_after == STUCK)]


def _twin_growth(kernel: CoupledKernel, z0: np.ndarray, end_xy: np.ndarray, s: MapSettings) -> float:
    """Midspan separation at the window's end of a twin run kicked by twin_kick, over the kick."""
    system, n = kernel.system, kernel.system.n_modes
    scale = max(float(np.abs(z0[:n]).max()), 1e-12)
    z1 = z0.copy()
    z1[:n] += s.twin_kick * scale
    kick = float(np.linalg.norm(system.arrays.maps[0] @ (z1[:n] - z0[:n])))
    end = _midspan(system, kernel.run(z1, s.window_s).z_end[None, :])[0]
    return float(np.linalg.norm(end - end_xy)) / kick


def _word(ssi: float, sticks: int, growth: float, contact: float, direction: str, s: MapSettings):
    if sticks > 0:
        return STICK_SLIP, "bit sticks"
    if ssi >= s.ssi_threshold:
        return STICK_SLIP, f"SSI >= {s.ssi_threshold:g}"
    if growth >= s.chaos_growth:
        return CHAOTIC, f"twin growth >= {s.chaos_growth:g}"
    if contact >= s.contact_threshold and direction in (BACKWARD, FORWARD):
        return (BACKWARD_WHIRL if direction == BACKWARD else FORWARD_WHIRL), "contact + whirl direction"
    return STABLE_ROTATION, "none of the above"


def classify_point(task) -> MapPoint:
    """One map point from ``task = (cfg, wob_kn, rpm, settings)`` (a tuple: it crosses processes)."""
    cfg, wob_kn, rpm, s = task
    system = _system(cfg, wob_kn, rpm)
    kernel = CoupledKernel(system)
    z0 = _settled(kernel, s)
    run = kernel.run(z0, s.window_s, t0=s.settle_s, sample_dt_s=s.sample_dt_s)
    w = system.bit_speed(run.z)
    est = severity(run.t, w, _severity_settings(s.window_s))
    sticks = len(_stick_times(run))
    xy = _midspan(system, run.z)
    orbit = whirl(xy[:, 0], xy[:, 1], s.sample_dt_s)
    contact = float(np.mean(run.flags[:, 1] != 0))
    growth = _twin_growth(kernel, z0, _midspan(system, run.z_end[None, :])[0], s)
    regime, rule = _word(est.severity, sticks, growth, contact, orbit.direction, s)
    return MapPoint(float(wob_kn), float(rpm), regime, rule, est.severity, est.stick_fraction, sticks,
                    float(w.min()), float(w.max()), orbit.direction, orbit.frequency_hz, contact, growth)


def _pool_map(fn, tasks: list, workers: int) -> list:
    if workers <= 1:
        return [fn(t) for t in tasks]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(fn, tasks))


def regime_map(cfg: ModelConfig, s: MapSettings) -> list[MapPoint]:
    """Every (WOB, rpm) point of ``s``, WOB-major."""
    tasks = [(cfg, wob, rpm, s) for wob in s.wob_kn for rpm in s.rpm]
    return _pool_map(classify_point, tasks, s.workers)


def stick_slip_boundary(points: list[MapPoint]) -> dict:
    """rpm -> the lowest mapped WOB [kN] with stick-slip (None: none at that rpm)."""
    out = {}
    for p in sorted(points, key=lambda p: (p.rpm, p.wob_kn)):
        out.setdefault(p.rpm, None)
        if out[p.rpm] is None and p.regime == STICK_SLIP:
            out[p.rpm] = p.wob_kn
    return out


@dataclass(frozen=True)
class CycleRecord:
    wob_kn: float
    rpm: float
    t: np.ndarray               # [s] from the end of the settle
    bit_speed: np.ndarray       # [rad/s]
    bit_torque: np.ndarray      # friction torque on the bit [N m] (the reaction while stuck)
    stuck: np.ndarray           # bool per sample
    period_s: float | None      # the severity's period (median between mean up-crossings) [s]; None: < 2 cycles


def _bit_torques(system: CoupledSystem, z: np.ndarray, flags: np.ndarray) -> np.ndarray:
    bit = bit_friction(system.cfg)
    w = system.bit_speed(z)
    scratch = np.zeros((1, system.state_size))
    return np.array([reaction_torque(zi, fi, system.arrays, scratch) if fi[2] == STUCK
                     else bit.slip_torque(wi, float(fi[2])) for zi, fi, wi in zip(z, flags, w)])


def stick_slip_cycle(cfg: ModelConfig, s: MapSettings) -> CycleRecord:
    """Bit speed and torque over ``cycle_span_s`` after the settle at the cycle's point."""
    system = _system(cfg, s.cycle_wob_kn, s.cycle_rpm)
    kernel = CoupledKernel(system)
    run = kernel.run(_settled(kernel, s), s.cycle_span_s, t0=s.settle_s, sample_dt_s=s.sample_dt_s)
    w = system.bit_speed(run.z)
    est = severity(run.t, w, _severity_settings(s.cycle_span_s))
    return CycleRecord(s.cycle_wob_kn, s.cycle_rpm, run.t - s.settle_s, w, _bit_torques(system, run.z, run.flags),
                       run.flags[:, 2] == STUCK, est.period_s)


@dataclass(frozen=True)
class LyapunovPoint:
    rpm: float
    wob_kn: float
    max_lyapunov: float         # [1/s]
    ci_low: float | None        # the 95 % interval [1/s] (None: undefined, too few intervals)
    ci_high: float | None
    intervals: int
    switches: int               # contact and bit switches the tangent vectors went through


def _lyapunov_point(task) -> LyapunovPoint:
    from drillstring_analysis.chaos.lyapunov import lyapunov_spectrum
    from drillstring_analysis.drillstring.coupled_flow import CoupledTangentFlow
    cfg, rpm, s = task
    system = _system(cfg, s.lyap_wob_kn, rpm)
    flow = CoupledTangentFlow(CoupledKernel(system))
    res = lyapunov_spectrum(flow, system.initial_state(), settle_time=s.lyap_settle_s,
                            n_intervals=s.lyap_intervals, interval=s.lyap_interval_s, k=1)
    low, high = (None if not math.isfinite(v) else v for v in res.max_lyapunov_ci)
    return LyapunovPoint(float(rpm), s.lyap_wob_kn, res.max_lyapunov, low, high, res.intervals,
                         flow.switch_count)


def lyapunov_over_rpm(cfg: ModelConfig, s: MapSettings) -> list[LyapunovPoint]:
    """lambda_max with its interval at ``lyap_wob_kn`` for each of ``lyap_rpm``."""
    return _pool_map(_lyapunov_point, [(cfg, rpm, s) for rpm in s.lyap_rpm], s.workers)


def map_table(points: list[MapPoint]) -> str:
    """The map as a fixed-width text table, one line per point."""
    head = (f"{'WOB kN':>7} {'rpm':>6}  {'regime':<16} {'SSI':>6} {'stick':>6} {'sticks':>6} "
            f"{'bit min':>8} {'bit max':>8} {'whirl':>9} {'f Hz':>7} {'contact':>7} {'twin':>9}  rule")
    rows = [f"{p.wob_kn:7.0f} {p.rpm:6.0f}  {p.regime:<16} {p.ssi:6.3f} {p.stick_fraction:6.3f} {p.sticks:6d} "
            f"{p.bit_min_rad_s:8.3f} {p.bit_max_rad_s:8.3f} {p.whirl_direction:>9} {p.whirl_hz:7.3f} "
            f"{p.contact_fraction:7.3f} {p.twin_growth:9.3g}  {p.rule}" for p in points]
    return "\n".join([head, *rows])


def _interval(p: LyapunovPoint) -> str:
    return "undefined" if p.ci_low is None else f"[{p.ci_low:+.4f}, {p.ci_high:+.4f}]"


def lyapunov_table(points: list[LyapunovPoint]) -> str:
    head = f"{'rpm':>6} {'WOB kN':>7} {'lambda_max 1/s':>15} {'95 % interval':>24} {'switches':>9}"
    rows = [f"{p.rpm:6.0f} {p.wob_kn:7.0f} {p.max_lyapunov:+15.4f} {_interval(p):>24}{p.switches:9d}"
            for p in points]
    return "\n".join([head, *rows])


def summary(points, cycle: CycleRecord | None, lyap) -> dict:
    """JSON-ready figures (no NaN: a missing period is None)."""
    return {"map": [asdict(p) for p in points],
            "boundary_wob_kn": {str(k): v for k, v in stick_slip_boundary(points).items()},
            "cycle": None if cycle is None else {"wob_kn": cycle.wob_kn, "rpm": cycle.rpm,
                                                 "period_s": cycle.period_s,
                                                 "bit_peak_rad_s": float(cycle.bit_speed.max()),
                                                 "torque_range_nm": [float(cycle.bit_torque.min()),
                                                                     float(cycle.bit_torque.max())]},
            "lyapunov": [asdict(p) for p in lyap]}
