"""ue_adl side files: processed angles and the participant sheet."""

import pytest
from conftest import MOCAP_DIR

from twin.errors import InputFormatError
from twin.mocap.datasets import read_adl_info, read_ue_adl_angles

UE = MOCAP_DIR / "ue_adl"


def test_angles_table():
    t = read_ue_adl_angles(UE / "ADL001" / "ADL001FR1angles.csv")
    assert t.columns[0] == "Finger Velocity" and "elbow flexion-extension" in t.columns
    elbow = t.values[:, t.columns.index("elbow flexion-extension")]
    assert -5 < elbow.min() < 20 and 60 < elbow.max() < 160  # degrees: extends, then flexes


def test_participant_sheet():
    info = read_adl_info(UE / "ADLinfo.xlsx")
    a = info["ADL001"]
    assert a["height_m"] == pytest.approx(1.702)
    assert (a["right_upper_arm_m"], a["right_forearm_m"]) == pytest.approx((0.325, 0.255))
    assert "ADL017" not in info  # listed, not yet measured


def test_bad_angles_file(tmp_path):
    bad = tmp_path / "a.csv"
    bad.write_text("Finger Velocity,x\n1,2\n3\n")
    with pytest.raises(InputFormatError, match=r"a\.csv: line 3: 1 fields, expected 2"):
        read_ue_adl_angles(bad)
