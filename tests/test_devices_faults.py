"""The --faults SPEC grammar."""

import pytest

from twin.devices.faults import DEFAULT_DISCONNECT_S, FaultSpec, TimedFault
from twin.errors import InputFormatError


def test_parses_the_documented_example():
    spec = FaultSpec.parse("corrupt=0.01,garbage=0.005,stall=500:200ms,disconnect=800,seed=3")
    assert spec.corrupt_p == 0.01 and spec.garbage_p == 0.005 and spec.seed == 3
    assert spec.stalls == (TimedFault(500, 0.2),)
    assert spec.disconnects == (TimedFault(800, DEFAULT_DISCONNECT_S),)


def test_repeated_timed_faults_are_sorted_and_units_work():
    spec = FaultSpec.parse("stall=900:0.1s,stall=100:50ms,disconnect=5:1s,drift=-250ppm")
    assert [s.at_frame for s in spec.stalls] == [100, 900]
    assert spec.stalls[1].duration_s == pytest.approx(0.1)
    assert spec.disconnects[0].duration_s == 1.0 and spec.drift_ppm == -250.0


def test_empty_spec_injects_nothing():
    assert FaultSpec.parse(None) == FaultSpec.parse("") == FaultSpec()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("corrupt=2", "within 0..1"),
        ("corrupt=x", "not a probability"),
        ("stall=500", "FRAME:DURATION"),
        ("stall=500:200", "200ms"),
        ("stall=-1:20ms", "non-negative integer"),
        ("wobble=1", "unknown key 'wobble'"),
        ("corrupt", "KEY=VALUE"),
        ("drift=fast", "not a number"),
    ],
)
def test_bad_items_name_the_problem(text, message):
    with pytest.raises(InputFormatError, match=message):
        FaultSpec.parse(text)
