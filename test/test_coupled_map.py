"""The coupled regime map at the field preset (drillstring_analysis.studies.coupled_map, issue 20 item 5).

The physics of the boundary: steady rotation at bit speed w loses stability where the bit's
velocity weakening, -dT_b/dw = wob R_b (mu_sb - mu_cb) (gamma_b / v_f) exp(-gamma_b w / v_f),
outweighs the string's torsional damping.  The weakening is proportional to WOB and decays
exponentially with the speed, so the critical WOB rises with rpm: stick-slip fills the high-WOB,
low-rpm corner, and the lowest WOB with stick-slip does not decrease as rpm rises (the region
shrinks towards low rpm; read as rpm against WOB, the boundary rpm rises with WOB).  That is
what the test asserts of the quick map, for 3 start-ups 1e-9 apart (the stick-slip points are
chaotic: only the regime words are asserted, never a trajectory).
"""
import math
import re
from dataclasses import replace

import pytest

from drillstring_analysis.cli import coupled_map as cli
from drillstring_analysis.drillstring.stick_slip import STICK_SLIP
from drillstring_analysis.drillstring.whirl import BACKWARD, BACKWARD_WHIRL, FORWARD_WHIRL, MIXED
from drillstring_analysis.studies import coupled_map as cm


def _point(wob, rpm, regime, **kw):
    base = dict(rule="", ssi=0.1, stick_fraction=0.0, sticks=0, bit_min_rad_s=1.0, bit_max_rad_s=2.0,
                whirl_direction=BACKWARD, whirl_hz=-1.0, contact_fraction=1.0, twin_growth=1.0)
    return cm.MapPoint(wob, rpm, regime, **{**base, **kw})


def test_the_rules_decide_in_their_order():
    s = cm.MapSettings()
    assert cm._word(0.1, 1, 1e9, 1.0, BACKWARD, s) == (STICK_SLIP, "bit sticks")
    assert cm._word(0.8, 0, 1e9, 1.0, BACKWARD, s)[0] == STICK_SLIP            # SSI at the threshold
    assert cm._word(0.79, 0, 1e4, 1.0, BACKWARD, s)[0] == cm.CHAOTIC
    assert cm._word(0.79, 0, 9e3, 0.5, BACKWARD, s)[0] == BACKWARD_WHIRL
    assert cm._word(0.79, 0, 9e3, 0.5, "forward", s)[0] == FORWARD_WHIRL
    assert cm._word(0.79, 0, 9e3, 0.49, BACKWARD, s)[0] == cm.STABLE_ROTATION  # off the wall
    assert cm._word(0.79, 0, 9e3, 1.0, MIXED, s)[0] == cm.STABLE_ROTATION


def test_boundary_is_the_lowest_stick_slip_wob_per_rpm():
    points = [_point(w, r, STICK_SLIP if w >= b else BACKWARD_WHIRL)
              for r, b in ((20.0, 50.0), (40.0, 150.0), (100.0, 1e9)) for w in (50.0, 150.0, 250.0)]
    assert cm.stick_slip_boundary(points) == {20.0: 50.0, 40.0: 150.0, 100.0: None}
    assert len(cm.map_table(points).splitlines()) == 10


def test_settings_reject_bad_values_by_name():
    with pytest.raises(ValueError, match="^settle_s:"):
        cm.MapSettings(settle_s=-1.0)
    with pytest.raises(ValueError, match="^workers:"):
        cm.MapSettings(workers=-1)


def _assert_boundary_physics(points):
    words = {(p.wob_kn, p.rpm): p.regime for p in points}
    assert words[(250.0, 20.0)] == words[(150.0, 20.0)] == STICK_SLIP     # high WOB, low rpm
    assert words[(50.0, 100.0)] != STICK_SLIP                            # low WOB, high rpm
    boundary = cm.stick_slip_boundary(points)
    levels = [math.inf if boundary[r] is None else boundary[r] for r in sorted(boundary)]
    assert levels == sorted(levels)                                      # does not decrease with rpm
    for (wob, rpm), word in words.items():                               # stick-slip above the boundary
        assert (word == STICK_SLIP) == (boundary[rpm] is not None and wob >= boundary[rpm])


@pytest.mark.slow
@pytest.mark.chaotic
def test_quick_map_command_writes_the_figures_and_the_physics_holds(tmp_path, capsys):
    """``coupled_map --quick`` (2 workers, about 20 s): the three PNGs, every printed number
    finite, the boundary property above; then the same map from two more start-ups (+-1e-9 on
    the first lateral modal coordinate)."""
    assert cli.main(["--quick", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    for name in ("regime_map.png", "stick_slip_cycle.png", "lyapunov_rpm.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    assert not re.search(r"\b(nan|inf)\b", text, re.IGNORECASE)
    numbers = [float(x) for x in re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", text)]
    assert len(numbers) > 100 and all(math.isfinite(x) for x in numbers)
    assert "stick-slip boundary" in text and "lambda_max" in text
    cfg = cm.field_config()
    for kick in (0.0, 1e-9, -1e-9):
        _assert_boundary_physics(cm.regime_map(cfg, replace(cm.QUICK, start_kick=kick)))
