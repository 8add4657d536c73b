"""The walker's touch-down rule (walker.guards.touchdown_action), on witnesses built by hand."""
import pytest

from exuwalker.hybrid.stepmap import StepFailure
from exuwalker.walker.guards import touchdown_action


def _w(ahead, swing_vx):
    return {"ahead": ahead, "swing_vx": swing_vx}


def test_ahead_is_a_heel_strike():
    assert touchdown_action(_w(0.2, -0.5), 0.01, True, 0.3) == "heel_strike"


def test_behind_is_scuffing_where_it_fails():
    with pytest.raises(StepFailure) as e:
        touchdown_action(_w(-0.05, 0.4), 0.01, True, 0.3)
    assert e.value.code == "scuffing"


def test_behind_where_ignored_is_a_graze_moving_forward_and_a_fall_moving_backward():
    assert touchdown_action(_w(-0.05, 0.4), 0.01, False, 0.3) is None
    with pytest.raises(StepFailure) as e:
        touchdown_action(_w(-0.05, -0.4), 0.01, False, 0.3)
    assert e.value.code == "fall" and "behind the stance foot" in e.value.reason
