"""User profiles from the paper's transfer table."""

import pytest

from twin.body.profile import PAPER_PROFILES, UserProfile


def test_paper_profiles_in_cm():
    assert set(PAPER_PROFILES) == {"train", "user1", "user2", "user3"}
    u3 = PAPER_PROFILES["user3"]
    assert (u3.chest_circumference_cm, u3.shoulder_width_cm, u3.upper_arm_circumference_cm) == (
        96,
        50,
        34.5,
    )
    assert u3.upper_arm_m is None


def test_lengths_from_height_or_measured():
    p = UserProfile("x", 95, 44, 28, height_m=1.70)
    assert p.upper_arm_m == pytest.approx(0.3162) and p.forearm_m == pytest.approx(0.2482)
    q = UserProfile("y", 95, 44, 28, height_m=1.70, forearm_length_m=0.255)
    assert q.forearm_m == 0.255
    with pytest.raises(ValueError, match="given in mm"):
        UserProfile("z", 980, 44, 28)


def test_arm_area_ratio_is_the_girth_ratio_squared():
    train, u3 = PAPER_PROFILES["train"], PAPER_PROFILES["user3"]
    assert train.arm_area_ratio(train) == 1.0
    assert u3.arm_area_ratio(train) == pytest.approx((34.5 / 28.0) ** 2)
    assert PAPER_PROFILES["user2"].arm_area_ratio(train) < 1.0  # the thinner arm
