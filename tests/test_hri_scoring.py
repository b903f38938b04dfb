"""Scoring on hand-built trials: a known miss, a known unnecessary stop, a known success."""

import numpy as np

from twin.hri.scoring import score_trial

DT = 0.01


def _trial(n=300):
    return {
        "now": np.full(n, 0.40),
        "ahead": np.full(n, 0.40),
        "speed": np.ones(n),
        "stop": np.zeros(n, dtype=bool),
        "contacts": np.zeros(n, dtype=int),
        "mesh": np.full(n, 0.40),
    }


def _score(t):
    return score_trial(DT, t["now"], t["ahead"], t["speed"], t["stop"], t["contacts"], t["mesh"])


def test_clear_trial_without_stops_is_a_success():
    s = _score(_trial())
    assert s.outcome == "success" and not s.stop_needed


def test_arm_in_the_way_and_robot_keeps_going_is_a_missed_stop():
    t = _trial()
    t["ahead"][100:160] = 0.05
    t["now"][130:160] = 0.08  # the robot arrives at the arm and never stopped
    s = _score(t)
    assert s.stop_needed and s.outcome == "missed_stop" and s.missed_ticks > 0


def test_stopping_in_time_is_a_success():
    t = _trial()
    t["ahead"][100:200] = 0.05
    t["now"][140:200] = 0.08
    t["stop"][100:210] = True
    t["speed"][110:210] = 0.0
    t["speed"][100:110] = np.linspace(1, 0, 10)  # braking on the stop it was given
    s = _score(t)
    assert s.stop_needed and s.outcome == "success"


def test_stopping_for_an_arm_far_away_is_an_unnecessary_stop():
    t = _trial()
    t["stop"][50:150] = True
    t["speed"][50:150] = 0.0
    s = _score(t)
    assert not s.stop_needed and s.outcome == "unnecessary_stop"
    assert s.spurious_stop_s > 0.9


def test_a_contact_while_moving_is_a_miss_even_if_brief():
    t = _trial()
    t["contacts"][120:122] = 1
    s = _score(t)
    assert s.stop_needed and s.outcome == "missed_stop" and s.moving_contacts == 2


def test_estimate_rmse_counts_live_ticks_with_an_estimate_and_the_near_ones():
    from twin.hri.scoring import NEAR_M, estimate_rmse_mm

    n = 6
    true_elbow, true_wrist = np.zeros((n, 3)), np.ones((n, 3))
    est_elbow = true_elbow + np.array([0.03, 0.04, 0.0])  # 50 mm off everywhere
    est_wrist = true_wrist.copy()
    est_wrist[:, 2] += [0.0, 0.0, 0.1, 0.1, 0.2, 0.2]  # 100 mm far, 200 mm near
    est_wrist[1] = np.nan  # no estimate this tick
    live = np.array([False, True, True, True, True, True])  # tick 0: pre-roll
    now = np.array([1.0, 1.0, 1.0, 1.0, NEAR_M - 0.01, 0.0])
    out = estimate_rmse_mm(live, true_elbow, true_wrist, est_elbow, est_wrist, now)
    assert out["elbow_estimate_rmse_mm"] == 50.0
    assert out["wrist_estimate_rmse_mm"] == round(1000 * np.sqrt((0.01 * 2 + 0.04 * 2) / 4), 1)
    assert out["wrist_estimate_rmse_near_mm"] == 200.0
    assert out["elbow_estimate_rmse_near_mm"] == 50.0


def test_estimate_rmse_is_none_without_estimates():
    from twin.hri.scoring import estimate_rmse_mm

    n = 4
    nan = np.full((n, 3), np.nan)
    out = estimate_rmse_mm(
        np.ones(n, bool), np.zeros((n, 3)), np.zeros((n, 3)), nan, nan, np.zeros(n)
    )
    assert set(out.values()) == {None}
