"""The scene's rest threshold and time steps as strings, from Python (docs/rest-rule.md)."""

import pytest

import springbench as sb


def test_the_study_rope_keeps_1e_3_joules_and_the_block_rests():
    rope = sb.Scene.rope()
    r = sb.run(rope, "backward-euler", 0.01)
    assert r.rest_threshold_j == 1e-3
    # The default block releases 8.7e-4 J: its threshold is 2 % of that, and VBD rests.
    block = sb.Scene.from_spec("block")
    r = sb.run(block, "vbd", 0.01)
    assert r.outcome == "rest"
    assert 1.7e-5 < r.rest_threshold_j < 1.8e-5
    assert 0.0 < r.time_to_rest_s <= 0.1
    # An absolute threshold wins: 1e-3 J is above anything the block's Ek reaches.
    r = sb.run(block, "vbd", 0.01, horizon=3.0, rest_threshold=1e-3)
    assert r.outcome == "horizon" and r.rest_threshold_j == 1e-3


def test_time_steps_as_fractions_and_frame_rates():
    rope = sb.Scene.rope()
    assert sb.run(rope, "backward-euler", "1/60", horizon=0.5).time_step_s == 1.0 / 60.0
    assert sb.run(rope, "backward-euler", "60fps", horizon=0.5).time_step_s == 1.0 / 60.0
    for bad in ["0fps", "1/0", "-1/60", "soon"]:
        with pytest.raises(sb.OptionError, match="invalid time_step"):
            sb.run(rope, "backward-euler", bad)
