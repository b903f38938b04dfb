"""StallDetector: a gap of >= 50 ms without a valid frame is a stall, reported once."""

import pytest

from twin.devices.stall import STALL_THRESHOLD_S, StallDetector


def test_threshold_is_50_ms_and_boundaries_are_exact():
    assert STALL_THRESHOLD_S == 0.050
    d = StallDetector()
    d.start(0.0)
    assert not d.check(0.0499)
    assert d.due_s() == pytest.approx(0.050)
    assert d.check(0.050)
    assert d.due_s() is None
    assert d.check(0.2)  # still the same stall
    assert len(d.events) == 1 and d.events[0].detected_s == 0.050
    d.on_valid(0.25)
    assert not d.stalled
    assert d.events[0].duration_s == pytest.approx(0.25)


def test_regular_frames_never_stall():
    d = StallDetector()
    d.start(0.0)
    for k in range(1, 1000):
        d.on_valid(k * 0.01)
        assert not d.check(k * 0.01 + 0.005)
    assert d.events == []


def test_gap_seen_only_at_the_next_frame_is_still_recorded():
    d = StallDetector()
    d.on_valid(1.0)
    d.on_valid(1.2)  # no check in between (a batch, or a replay)
    assert len(d.events) == 1
    e = d.events[0]
    assert (e.last_valid_s, e.detected_s, e.end_s) == (1.0, 1.2, 1.2)


def test_not_watching_before_start():
    d = StallDetector(threshold_s=0.01)
    assert not d.check(100.0) and not d.watching
    with pytest.raises(ValueError):
        StallDetector(threshold_s=0.0)
