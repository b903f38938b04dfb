"""Policies: the paper's pause/resume rule, ISO/TS 15066 SSM, calibrated, oracle and none."""

import numpy as np
import pytest

from policies import POLICIES, Action, Observation, make_policy
from policies.geometry import ArmPoints
from policies.ssm import SpeedSeparation

# A robot capsule chain along x = 0.5 (a vertical post 0.3 m high).
ROBOT = np.array([[[0.5, 0.0, 0.8], [0.5, 0.0, 1.1]]])


def _obs(t, wrist_x, speed=0.5, arm=True, dx=0.0, region=None, hand_speed=0.0, stop_s=0.2):
    # Horizontal forearm along +x at z = 0.95: for wrist_x >= 0.1 the hand tip is at
    # wrist_x + 0.1 and the surface clearance to the post is 0.27 - wrist_x - dx.
    off = np.array([dx, 0.0, 0.0])
    points = ArmPoints(
        np.array([0.0, 0.0, 1.2]) + off,
        np.array([0.1, 0.0, 0.95]) + off,
        np.array([wrist_x, 0.0, 0.95]) + off,
    )
    return Observation(
        t_s=t,
        arm=points if arm else None,
        arm_error_m=0.1,
        robot_now=ROBOT,
        robot_ahead=ROBOT,
        robot_speed_mps=speed,
        stopping_time_s=stop_s,
        sensor_ok=True,
        arm_region_m=None if region is None else np.asarray(region, dtype=float),
        hand_speed_mps=hand_speed,
    )


def test_registry_names():
    assert set(POLICIES) == {"pause_resume", "calibrated", "ssm", "oracle", "none", "failsafe-only"}
    with pytest.raises(ValueError, match="unknown policy"):
        make_policy("nope")
    with pytest.raises(ValueError, match=r"learned:DIR"):
        make_policy("nope")


def test_failsafe_only_goes_and_leaves_pausing_to_the_loop():
    p = make_policy("failsafe-only")
    assert p.uses_estimate and not p.uses_ground_truth
    # Close, fast and without an arm: it still goes (the loop's fail-safe holds it).
    assert p.decide(_obs(0.0, 0.20, speed=1.0)).action is Action.GO
    assert p.decide(_obs(0.0, 0.20, arm=False)).action is Action.GO


def test_pause_resume_pauses_within_150mm_and_resumes_with_hysteresis_and_dwell():
    p = make_policy("pause_resume")
    assert p.decide(_obs(0.0, 0.10)).action is Action.GO  # 170 mm
    assert p.decide(_obs(0.1, 0.20)).action is Action.PAUSE  # 70 mm
    # Back to 160 mm: inside the hysteresis band (resume above 180 mm), keep holding.
    assert p.decide(_obs(1.0, 0.11)).action is Action.PAUSE
    assert p.decide(_obs(1.1, 0.05)).action is Action.GO  # 275 mm, dwell done
    # Far away but within the minimum dwell since the pause: still holding.
    p2 = make_policy("pause_resume")
    p2.decide(_obs(0.0, 0.20))
    assert p2.decide(_obs(0.2, -0.3)).action is Action.PAUSE
    assert p2.decide(_obs(0.8, -0.3)).action is Action.GO


def test_missing_estimate_pauses():
    assert make_policy("pause_resume").decide(_obs(0.0, 0.1, arm=False)).action is Action.PAUSE
    assert make_policy("ssm").decide(_obs(0.0, 0.1, arm=False)).action is Action.PAUSE


def test_none_never_stops():
    p = make_policy("none")
    assert p.decide(_obs(0.0, 0.3)).action is Action.GO


def test_ssm_protective_distance_follows_iso_ts_15066():
    p = SpeedSeparation(reaction_time_s=0.1, robot_uncertainty_m=0.01)
    obs = _obs(0.0, 0.0, speed=0.4)
    # v_h (T_r + T_s) + v_r T_r + v_r T_s / 2 + Z_d + Z_r
    expected = 1.0 * (0.1 + 0.2) + 0.4 * 0.1 + 0.5 * 0.4 * 0.2 + 0.1 + 0.01
    assert p.protective_distance_m(1.0, obs) == pytest.approx(expected)


def test_ssm_slows_then_stops_as_the_arm_approaches():
    p = SpeedSeparation()
    # One second apart, so the hand speed stays human: 0.35 and 0.2 m/s.
    actions = [
        p.decide(_obs(float(i), 0.1, dx=dx)).action for i, dx in enumerate([-0.5, -0.15, 0.05])
    ]
    assert actions == [Action.GO, Action.SLOW, Action.PAUSE]


def test_calibrated_margin_grows_with_the_region_and_the_hand_speed():
    # 170 mm of clearance: clear for the paper's rule. The calibrated rule adds the region,
    # the approach over reaction + stopping time (0.1 m/s floor x 0.25 s) and Z_r.
    assert make_policy("pause_resume").decide(_obs(0.0, 0.10)).action is Action.GO
    small = make_policy("calibrated").decide(_obs(0.0, -0.05, region=(0.0, 0.0)))
    assert small.action is Action.GO  # 320 mm - 30 mm of inflation: clear
    wide = make_policy("calibrated").decide(_obs(0.0, -0.05, region=(0.05, 0.15)))
    assert wide.action is Action.PAUSE  # the wrist's 150 mm region reaches the robot
    fast = make_policy("calibrated").decide(_obs(0.0, -0.05, region=(0.0, 0.0), hand_speed=1.0))
    assert fast.action is Action.PAUSE  # 1 m/s over 0.25 s: 250 mm of approach


def test_calibrated_inflation_terms():
    p = make_policy("calibrated")
    grow = p.inflation_m(_obs(0.0, 0.0, region=(0.02, 0.08), hand_speed=0.5, stop_s=0.3))
    approach = 0.5 * (p.reaction_time_s + 0.3)
    expected = np.array([0.02, 0.08, 0.08]) + approach + p.robot_uncertainty_m
    assert np.allclose(grow, expected)
    # The estimate's jitter is capped; a still estimate keeps the floor.
    capped = p.inflation_m(_obs(0.0, 0.0, region=(0.0, 0.0), hand_speed=50.0, stop_s=0.0))
    assert np.allclose(capped, p.max_hand_speed_mps * p.reaction_time_s + p.robot_uncertainty_m)


def test_calibrated_pauses_without_a_region_and_resumes_with_hysteresis():
    p = make_policy("calibrated")
    assert p.decide(_obs(0.0, -0.3, region=None)).action is Action.PAUSE
    q = make_policy("calibrated")
    assert q.decide(_obs(0.0, 0.20, region=(0.0, 0.0))).action is Action.PAUSE
    assert q.decide(_obs(0.2, -0.3, region=(0.0, 0.0))).action is Action.PAUSE  # dwell
    assert q.decide(_obs(0.6, -0.3, region=(0.0, 0.0))).action is Action.GO


def test_oracle_meets_a_fast_hand_over_the_stopping_time_the_paper_rule_does_not():
    # 170 mm of clearance, the hand coming at 1 m/s, 0.2 s to stop: 250 mm of approach.
    fast = dict(hand_speed=1.0, stop_s=0.2)
    assert make_policy("pause_resume").decide(_obs(0.0, 0.10, **fast)).action is Action.GO
    assert make_policy("oracle").decide(_obs(0.0, 0.10, **fast)).action is Action.PAUSE
    # A still hand: the oracle is the paper's rule.
    assert make_policy("oracle").decide(_obs(0.0, 0.10)).action is Action.GO


def test_policy_specs_with_parameters_and_their_file_safe_labels():
    from policies import policy_label
    from policies.pause_resume import PauseResume

    p = make_policy("pause_resume:clearance_m=0.25,hand_approach=true")
    assert isinstance(p, PauseResume) and p.clearance_m == 0.25 and p.hand_approach
    assert make_policy("calibrated:region_scale=0.5").region_scale == 0.5
    assert policy_label("pause_resume:clearance_m=0.25") == "pause_resume-clearance_m=0.25"
    assert "/" not in policy_label("oracle:clearance_m=../../x")
    for bad, why in [
        ("pause_resume:foo=1", "FIELD=VALUE"),
        ("pause_resume:clearance_m=x", "not a number"),
        ("pause_resume:clearance_m=inf", "not finite"),
        ("pause_resume:hand_approach=1", "true or false"),
    ]:
        with pytest.raises(ValueError, match=why):
            make_policy(bad)


def test_oracle_counts_only_the_hands_approach_towards_the_robot():
    import dataclasses

    base = _obs(0.0, 0.10, hand_speed=1.0, stop_s=0.2)  # the post is at +x
    away = dataclasses.replace(base, hand_velocity_mps=np.array([-1.0, 0.0, 0.0]))
    along = dataclasses.replace(base, hand_velocity_mps=np.array([0.0, 1.0, 0.0]))
    towards = dataclasses.replace(base, hand_velocity_mps=np.array([1.0, 0.0, 0.0]))
    assert make_policy("oracle").decide(away).action is Action.GO
    assert make_policy("oracle").decide(along).action is Action.GO
    assert make_policy("oracle").decide(towards).action is Action.PAUSE


def test_hand_speed_keeps_its_velocity():
    from twin.hri.control import HandSpeed

    h = HandSpeed()
    for k in range(5):
        speed = h.update(0.01 * k, np.array([0.02 * k, 0.0, 0.0]))
    assert speed == pytest.approx(2.0)
    np.testing.assert_allclose(h.velocity_mps, [2.0, 0.0, 0.0], atol=1e-9)
    h.update(0.05, None)
    np.testing.assert_array_equal(h.velocity_mps, np.zeros(3))
