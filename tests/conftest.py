"""Test-wide settings: headless rendering, the offline Menagerie copy, Rerun analytics off."""

import os
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("RERUN_TELEMETRY_ENABLED", "false")
# Rerun 0.41's viewer turns its analytics off when CI is set (TELEMETRY_ENABLED only
# governs its tracing).
os.environ.setdefault("CI", "1")
if "MENAGERIE_ROOT" not in os.environ and (SHARED / "menagerie").is_dir():
    os.environ["MENAGERIE_ROOT"] = str(SHARED / "menagerie")

MOCAP_DIR = SHARED / "mocap"
