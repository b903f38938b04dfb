"""The trial loop on the real scene: the oracle stops in time, none does not, seeds repeat."""

import json
from pathlib import Path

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


# --- the optimised loop against the code it replaced ---------------------------------------

#: Recorded with ``benchmarks/trial_equivalence.py --record DIR --seeds 1 --scenarios
#: blocking`` then ``--pack DIR --out`` this file. The optimised loop was checked against the
#: per-tick loop it replaced (fb9d8f4) on 16 trials before the seed streams and the
#: braking-aware look-ahead changed what a seed gives (BENCHMARKS.md); this record pins the
#: behaviour since, so any unintended change of a trial's outcome or decisions fails here.
#: Re-recorded when the Panda's self-contact was removed from the scene: its mesh distances
#: moved by ~1e-16 m here (80 trials against the previous record: BENCHMARKS.md).
#: Re-recorded for the device model fmg-3 and the default retrained on it: the pause_resume
#: trial follows the new estimate; the oracle's record came out bit-identical.
#: Re-recorded for the mean-read-out default (docs/results.md, Table I): the oracle's
#: summary and actions unchanged, its floats within 6e-12 (another host).
#: Re-recorded for the device model fmg-4 and the default retrained on it: the oracle's
#: record came out the same (actions and floats within 1e-9), pause_resume follows the new
#: estimate (still an unnecessary stop, paused 28.1 s instead of 28.9 s).
REFERENCE = Path(__file__).parent / "data" / "trial_reference.npz"


@pytest.mark.parametrize("policy", ["oracle", "pause_resume"])
def test_same_outcome_and_decisions_as_the_reference_loop(runner, policy):
    """Blocking trial 0 of batch seed 0, as recorded (see REFERENCE): the same summary, the
    same action at every tick; path speed, mesh distance and capsule clearances within
    1e-9 (the record is bit-identical on the machine that made it, but another CPU's SIMD
    paths in MuJoCo, BLAS and numpy round differently: 1e-14 on an AVX-512 host)."""
    from policies import make_policy
    from twin.hri.batch import trial_seed
    from twin.hri.sensing import estimate_stream_for

    ref = np.load(REFERENCE, allow_pickle=False)
    config = TrialConfig("blocking", 0, trial_seed(0, "blocking", 0), policy)
    tid = config.trial_id
    motion, description = runner.motion_for(config)
    p = make_policy(policy)
    stream = estimate_stream_for(motion, config.seed, "default") if p.uses_estimate else None
    result = runner.run(config, motion, stream, p, description)
    summary = result.summary()
    expected = json.loads(str(ref["summaries_json"]))[tid]
    for key in ("outcome", "stop_needed", "hazard_s", "missed_ticks", "spurious_stop_s"):
        assert summary[key] == expected[key], key
    for key in ("contacts", "min_true_distance_mm", "time_paused_s", "completion_time_s"):
        assert summary[key] == expected[key], key
    log = result.log.arrays()
    np.testing.assert_array_equal(log["action"], ref[f"{tid}/action"])
    for key in ("path_speed", "mesh_distance_m", "true_clearance_now_m", "true_clearance_ahead_m"):
        np.testing.assert_allclose(log[key], ref[f"{tid}/{key}"], rtol=0, atol=1e-9)
    assert set(result.stage_s) >= {"physics", "control", "estimator", "policy", "ground_truth"}
    assert sum(result.stage_s.values()) <= result.wall_time_s
