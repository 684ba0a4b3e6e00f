"""MeasuredChaosCore: the sliding window and periodic verdict the analysis node runs for
``source:=measured``, driven sample by sample without DDS."""
import numpy as np
import pytest

from drillstring_analysis.live.measured import MeasuredChaosCore, MeasuredSettings
from test_data_chaos import henon_x, lorenz_x, periodic


def feed_all(core, x, dt, t0=0.0):
    for i, v in enumerate(x):
        assert core.feed(t0 + i * dt, [v]) is None


def test_window_slides_and_verdicts_follow_the_signal():
    core = MeasuredChaosCore(MeasuredSettings(window_s=60.0, min_window_s=20.0))
    dt = 0.01
    feed_all(core, periodic(1500, dt), dt)
    assert core.update() is None                       # 15 s < min_window_s
    feed_all(core, periodic(6000, dt)[1500:], dt, 15.0)
    first = core.update()
    assert first.verdict == "regular" and abs(first.max_lyapunov) < 0.09
    assert first.span_s == pytest.approx(59.99, abs=0.02)
    level, message, values = core.diagnostics()        # the regime detail reaches /diagnostics
    assert level == 0 and values["regime"] == "limit cycle" and message.startswith("measured: limit cycle, period 1.01 s")
    assert float(values["limit_cycle_period_s"]) == pytest.approx(1.0137, rel=0.01)
    assert float(values["limit_cycle_amplitude"]) == pytest.approx(2.29, rel=0.03)
    assert float(values["limit_cycle_variation_percent"]) < 1.0        # no noise, no jitter
    lor = lorenz_x(6001, dt)
    feed_all(core, lor[1:], dt, 60.0)                   # the window now holds Lorenz only
    assert core.span_s <= 60.0
    second = core.update()
    assert second.verdict == "chaotic", second.reasons
    # live settings on a 60 s window: a coarser estimate than the batch targets (10 % on 100 s)
    assert second.max_lyapunov == pytest.approx(0.906, rel=0.25)
    kv = second.key_values()
    assert kv["source"] == "measured" and kv["verdict"] == "chaotic" and kv["regime"] == "chaotic"
    assert "limit_cycle_period_s" not in kv
    assert second.cpu_time_s < 1.0                     # the target (0.3 s) is shown by the bench


def test_bad_samples_are_counted_and_skipped():
    core = MeasuredChaosCore(MeasuredSettings(fields=("a", "b")))
    assert core.feed(1.0, [0.0, 1.0]) is None
    assert core.feed(0.5, [0.0, 1.0]) == "out of order"
    assert core.feed(2.0, [np.nan, 1.0]) == "non-finite value"
    assert core.feed(float("nan"), [0.0, 1.0]) == "non-finite time"
    assert "channels" in core.feed(3.0, [1.0])
    assert sum(core.dropped.values()) == 4 and len(core.samples) == 1


def test_jittered_delivery_is_resampled():
    rng = np.random.default_rng(0)
    x = henon_x(3000)
    core = MeasuredChaosCore(MeasuredSettings(window_s=3000.0, min_window_s=100.0))
    for i, v in enumerate(x):
        core.feed(i * 1.0 + rng.uniform(-0.01, 0.01), [v])
    values, dt = core.window()
    assert dt == pytest.approx(1.0, abs=0.01) and len(values) == pytest.approx(3000, abs=2)
    assert core.update().verdict == "chaotic"


def test_stick_slip_window_reports_the_limit_cycle_and_no_nan():
    """The rig's bit speed at 1 kHz: a 4 s window is too short (undetermined, "n/a" figures, no
    NaN), the full 18 s a limit cycle at 2.6 Hz, on /diagnostics through diagnostics()."""
    from drillstring_analysis.chaos.data import reference_series
    rpm, dt = reference_series.stick_slip(seed=4)
    core = MeasuredChaosCore(MeasuredSettings(window_s=20.0, min_window_s=3.9))
    feed_all(core, rpm[:4000], dt)
    early = core.update()
    assert early.verdict == "undetermined" and "too short" in early.reasons[0]
    values = core.diagnostics()[2]
    assert values["max_lyapunov_1_s"] == "n/a" and not any("nan" in v for v in values.values())
    feed_all(core, rpm[4000:], dt, 4000 * dt)
    v = core.update()
    assert v.verdict == "regular" and v.regime == "limit cycle", v.reasons
    level, message, values = core.diagnostics()
    assert level == 0 and "limit cycle" in message
    assert 1 / float(values["limit_cycle_period_s"]) == pytest.approx(2.6, rel=0.02)
    assert float(values["limit_cycle_amplitude"]) == pytest.approx(197, rel=0.06)
    assert float(values["limit_cycle_variation_percent"]) < 5


def test_settings_are_validated():
    with pytest.raises(ValueError, match="window_s"):
        MeasuredSettings(window_s=0.0)
    with pytest.raises(ValueError, match="min_window_s"):
        MeasuredSettings(window_s=10.0, min_window_s=20.0)


def test_messages_fields_flag_and_agreement():
    from types import SimpleNamespace as NS
    core = MeasuredChaosCore(MeasuredSettings(window_s=200.0, min_window_s=50.0,
                                              fields=("midspan_x", "linear_acceleration.x")))
    level, message, values = core.diagnostics()
    assert values["verdict"] == "waiting" and values["source"] == "measured"
    x = henon_x(600)
    for i, v in enumerate(x):
        header = NS(stamp=NS(sec=i // 4, nanosec=(i % 4) * 250_000_000))   # 4 samples per second
        msg = NS(header=header, name=["spindle", "midspan_x"], position=[0.0, v],
                 linear_acceleration=NS(x=-v, y=0.0, z=0.0))
        assert core.feed_message(msg, now_s=-1.0) is None
    assert core.feed_message(NS(data=1.0), now_s=1e3) == "field not in message"
    assert core.window()[1] == pytest.approx(0.25)
    assert core.flag is None
    v = core.update()
    assert v.verdict == "chaotic" and core.flag is True
    level, message, values = core.diagnostics()
    assert level == 2 and values["verdict"] == "chaotic" and values["dropped_measured.field not in message"] == "1"
    level, message, values = core.diagnostics((0, "periodic", {"rpm": "45.000"}, "periodic"))
    assert level == 2 and message.startswith("periodic; measured: chaotic")
    assert values["source"] == "both" and values["rpm"] == "45.000" and values["measured_verdict"] == "chaotic"
    assert values["agreement"] == "disagree"
    assert core.diagnostics((2, "chaotic", {}, "chaotic"))[2]["agreement"] == "agree"
    assert core.diagnostics((1, "settling", {}, "settling"))[2]["agreement"] == "unknown"


@pytest.mark.chaotic
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gaps_are_counted_and_the_window_restarts_after_them(seed):
    """Henon every 0.5 s (stamps exact in binary) with 1, 2 and 5 samples lost and then a jump of
    the stamps: the lost samples are counted exactly, the jump once, and the window holds only
    the contiguous tail after the last gap, unchanged by the resampling (interpolating over a
    gap would join two pieces of orbit: a Henon window with one such point gives a lower
    lambda).  lambda of the tail (2000 iterations): within 10 %, the batch target at 2000."""
    dt = 0.5
    x = henon_x(5000, seed)
    lost = {700, 1500, 1501} | set(range(2200, 2205))
    core = MeasuredChaosCore(MeasuredSettings(window_s=5000.0, min_window_s=200.0))
    for i, v in enumerate(x[:3000]):
        if i not in lost:
            assert core.feed(i * dt, [v]) is None
    assert core.dropped == {"lost": 8}
    values, step = core.window()
    assert step == dt and np.array_equal(values[:, 0], x[2205:3000])
    jump_s = 37.3                                      # > JUMP_INTERVALS sample intervals
    feed_all(core, x[3000:], dt, 3000 * dt + jump_s)
    assert core.dropped == {"lost": 8, "time jump": 1} and core.received == 5000 - 8
    values, _ = core.window()
    assert np.array_equal(values[:, 0], x[3000:])
    v = core.update()
    assert v.verdict == "chaotic" and v.samples == 2000, v.reasons
    assert v.max_lyapunov * dt == pytest.approx(0.4192, rel=0.10)
    values = core.diagnostics()[2]
    assert values["dropped_measured.lost"] == "8" and values["dropped_measured.time jump"] == "1"
    assert values["samples_dropped"] == "9" and values["samples_received"] == str(4992)


def test_a_hole_in_a_jittered_stream_is_a_time_jump():
    """Stamps at receive time jitter, so single lost samples cannot be told from jitter there;
    a hole of many intervals still restarts the window (counted as one time jump)."""
    rng = np.random.default_rng(0)
    core = MeasuredChaosCore(MeasuredSettings(window_s=1000.0, min_window_s=10.0))
    t = np.arange(400) * 0.1 + rng.uniform(-0.002, 0.002, 400)
    t[200:] += 3.0                                     # 30 intervals without a sample
    for ti in t:
        assert core.feed(ti, [np.sin(ti)]) is None
    assert core.dropped == {"time jump": 1} and len(core.samples) == 200
