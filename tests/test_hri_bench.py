"""``twin bench trial``'s measurement: one real trial, its stages adding up to its wall time."""

import pytest

from twin.hri.bench import bench_trial
from twin.hri.trial import STAGES


def test_oracle_trial_is_timed_by_stage():
    result = bench_trial(policies=("oracle",))
    (t,) = result["trials"]
    assert t["policy"] == "oracle"
    assert t["outcome"] in ("success", "missed_stop", "unnecessary_stop")
    assert set(t["stage_s"]) == {*STAGES, "other"}
    assert t["stage_s"]["physics"] > 0 and t["stage_s"]["ground_truth"] > 0
    assert t["stage_s"]["device"] == 0.0  # the oracle wears no sensing in the loop
    assert sum(t["stage_s"].values()) <= t["wall_s"] * 1.01 + 1e-3
    assert 20.0 < t["simulated_s"] <= 31.5
    # Computed from the unrounded times; wall_s is rounded to 1 ms (0.14 % of a 0.35 s trial).
    ratio = t["simulated_s"] / t["wall_s"]
    assert t["realtime_factor"] == pytest.approx(ratio, rel=0.0005 / t["wall_s"] + 1e-3)
