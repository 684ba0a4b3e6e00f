"""MeasuredChaosCore: the sliding window and periodic verdict the analysis node runs for
``source:=measured``, driven sample by sample without DDS."""
import numpy as np
import pytest

from drillstring_analysis.data_chaos.measured import MeasuredChaosCore, MeasuredSettings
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
    lor = lorenz_x(6001, dt)
    feed_all(core, lor[1:], dt, 60.0)                   # the window now holds Lorenz only
    assert core.span_s <= 60.0
    second = core.update()
    assert second.verdict == "chaotic", second.reasons
    # live settings on a 60 s window: a coarser estimate than the batch targets (10 % on 100 s)
    assert second.max_lyapunov == pytest.approx(0.906, rel=0.25)
    kv = second.key_values()
    assert kv["source"] == "measured" and kv["verdict"] == "chaotic"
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
