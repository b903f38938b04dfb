"""The trial loop on the real scene: the oracle stops in time, none does not, seeds repeat."""

import numpy as np
import pytest

from twin.hri.trial import TrialConfig, TrialRunner


@pytest.fixture(scope="module")
def runner() -> TrialRunner:
    return TrialRunner()


@pytest.fixture(scope="module")
def blocking_results(runner):
    cfg = dict(scenario="blocking", index=0, seed=11)
    return {p: runner.run(TrialConfig(policy=p, **cfg)) for p in ("oracle", "none")}


def test_blocking_trial_needs_a_stop(blocking_results):
    assert blocking_results["oracle"].score.stop_needed
    assert blocking_results["none"].score.stop_needed


def test_oracle_stops_in_time_and_completes(blocking_results):
    r = blocking_results["oracle"]
    assert r.score.outcome == "success"
    assert r.score.time_paused_s > 0.5
    assert r.task_completed


def test_none_misses_the_needed_stop(blocking_results):
    r = blocking_results["none"]
    assert r.score.outcome == "missed_stop"
    assert r.score.time_paused_s == 0.0


def test_same_seed_same_outcome(runner, blocking_results):
    again = runner.run(TrialConfig("blocking", 0, 11, "oracle"))
    first = blocking_results["oracle"]
    assert again.summary() | {"wall_time_s": 0} == first.summary() | {"wall_time_s": 0}
    np.testing.assert_array_equal(again.log.arrays()["qpos"], first.log.arrays()["qpos"])


def test_pre_roll_holds_the_robot(blocking_results):
    a = blocking_results["oracle"].log.arrays()
    assert np.all(a["path_speed"][a["in_preroll"]] == 0.0)
