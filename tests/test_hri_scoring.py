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
