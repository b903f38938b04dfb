"""The frontier: points per policy spec pooled over the synthetic scenarios, and its figure."""

from twin.hri.frontier import frontier_points, plot_frontier


def _trial(scenario, policy, outcome):
    return {"scenario": scenario, "policy": policy, "outcome": outcome}


def test_points_pool_the_synthetic_scenarios_per_spec(tmp_path):
    trials = [
        _trial("blocking", "pause_resume", "success"),
        _trial("natural", "pause_resume", "missed_stop"),
        _trial("blocking", "pause_resume:clearance_m=0.25", "unnecessary_stop"),
        _trial("mocap", "pause_resume", "missed_stop"),  # not a frontier scenario
    ]
    points = {p["policy"]: p for p in frontier_points(trials)}
    assert set(points) == {"pause_resume", "pause_resume:clearance_m=0.25"}
    nominal = points["pause_resume"]
    assert nominal["trials"] == 2 and nominal["scenarios"] == ["blocking", "natural"]
    assert nominal["success_rate"] == 0.5 and nominal["missed_stop_rate"] == 0.5
    wide = points["pause_resume:clearance_m=0.25"]
    assert wide["base"] == "pause_resume" and wide["parameters"] == "clearance_m=0.25"
    assert wide["unnecessary_stop_rate"] == 1.0
    plot_frontier(tmp_path / "f.png", list(points.values()))
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
