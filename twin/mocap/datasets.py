"""The side files of the shared recordings: ue_adl's processed angles and participant sheet.

These are not joint-centre trajectories; they are read so every shipped file is usable and
checked (the participant sheet holds the tape-measured segment lengths).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.errors import InputFormatError

#: First column of a ue_adl ``...angles.csv`` file.
ANGLES_FIRST_COLUMN = "Finger Velocity"


@dataclass
class JointAngleTable:
    """ue_adl's own processed kinematics (degrees; finger velocity as given), 100 Hz.

    Attributes:
        file: the source file.
        columns: column names as in the file.
        values: (N, len(columns)) floats, NaN where empty.
    """

    file: str
    columns: tuple[str, ...]
    values: np.ndarray


def read_ue_adl_angles(path: str | Path) -> JointAngleTable:
    """Read a ue_adl ``...angles.csv`` (header row, then one numeric row per frame).

    Raises:
        InputFormatError: wrong header, ragged or non-numeric rows (naming the line).
    """
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            rows = [r for r in csv.reader(fh) if r]
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFormatError(f"{path}: cannot read: {exc}") from exc
    if not rows or rows[0][0].strip() != ANGLES_FIRST_COLUMN:
        raise InputFormatError(f"{path}: line 1 must start with {ANGLES_FIRST_COLUMN!r}")
    cols = tuple(c.strip() for c in rows[0])
    vals = []
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != len(cols):
            raise InputFormatError(f"{path}: line {i}: {len(r)} fields, expected {len(cols)}")
        try:
            vals.append([float(c) if c.strip() else np.nan for c in r])
        except ValueError as exc:
            raise InputFormatError(f"{path}: line {i}: {exc}") from exc
    if not vals:
        raise InputFormatError(f"{path}: no data rows")
    return JointAngleTable(str(path), cols, np.array(vals))


def read_adl_info(path: str | Path) -> dict[str, dict]:
    """ue_adl's ``ADLinfo.xlsx``: participant -> {height_m, mass_kg, and segment lengths (m)}.

    Upper-arm (UA) and forearm (LA) lengths are tape-measured, in mm in the sheet; rows
    without measurements (participants not yet recorded) are skipped.
    """
    import openpyxl

    path = Path(path)
    try:
        wb = openpyxl.load_workbook(path, read_only=True, data_only=True)
    except Exception as exc:  # openpyxl raises several types on bad files
        raise InputFormatError(f"{path}: not a readable xlsx: {exc}") from exc
    rows = list(wb.worksheets[0].iter_rows(values_only=True))
    header = [str(h).strip() if h is not None else "" for h in rows[0]]
    need = ["Participant", "Height", "Weight", "LUA", "LLA", "RUA", "RLA"]
    missing = [n for n in need if n not in header]
    if missing:
        raise InputFormatError(f"{path}: header lacks {missing}; found {header}")
    col = {n: header.index(n) for n in need}
    out = {}
    for r in rows[1:]:
        if r[col["Participant"]] is None or r[col["RUA"]] is None:
            continue
        out[str(r[col["Participant"]])] = {
            "height_m": float(r[col["Height"]]),
            "mass_kg": float(r[col["Weight"]]),
            "left_upper_arm_m": float(r[col["LUA"]]) / 1000,
            "left_forearm_m": float(r[col["LLA"]]) / 1000,
            "right_upper_arm_m": float(r[col["RUA"]]) / 1000,
            "right_forearm_m": float(r[col["RLA"]]) / 1000,
        }
    return out
