"""Table III's monotonicity check: the error may fall from one sensor set to a smaller one
by no more than the seeds' spread."""

from twin.reproduce.sensor_reduction import monotone_within_sd, retained


def _row(sensors, wrist, sd):
    return {"sensors": sensors, "wrist_rmse_mm": wrist, "wrist_sd_over_seeds": sd}


def test_a_fall_within_the_seed_sd_still_counts_as_rising():
    rows = [_row([1, 2, 3], 150.0, 6.0), _row([1, 2], 146.0, 3.0), _row([1], 170.0, 5.0)]
    assert monotone_within_sd(rows, "wrist") == {"monotone": True, "largest_drop_mm": 4.0}


def test_a_fall_beyond_the_seed_sd_is_not_monotone():
    rows = [_row([1, 2, 3], 198.0, 8.0), _row([1, 2], 169.0, 10.0), _row([1], 222.0, 9.0)]
    check = monotone_within_sd(rows, "wrist")
    assert not check["monotone"] and check["largest_drop_mm"] == 29.0


def test_repeated_sets_and_untrained_rows_are_skipped():
    rows = [
        _row([1, 2], 150.0, 1.0),
        _row([1, 2], 150.0, 1.0),
        _row([1], 160.0, 1.0),
        _row([], None, 0.0),
    ]
    assert monotone_within_sd(rows, "wrist") == {"monotone": True, "largest_drop_mm": 0.0}


def test_retained_keeps_sensors_at_or_above_the_threshold():
    assert retained([0.4, 0.5, 2.0, 1.0], 0.5) == [1, 2, 3]
    assert retained([0.4, 0.5], 3.0) == []
