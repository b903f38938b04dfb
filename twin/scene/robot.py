"""The robot: the Franka Emika Panda from MuJoCo Menagerie (``mujoco-menagerie`` package).

Online, ``mujoco-menagerie`` downloads and caches the model on first use; offline it
resolves a local copy through the ``MENAGERIE_ROOT`` environment variable.
"""

from __future__ import annotations

import os

import mujoco

from twin.errors import ModelResolutionError

PANDA_ROBOT = "franka_emika_panda"
PANDA_ENTRY = "panda"
#: The arm's revolute joints, base to flange.
PANDA_ARM_JOINTS: tuple[str, ...] = tuple(f"joint{i}" for i in range(1, 8))
#: Position actuators of the arm joints (actuator8 drives the gripper tendon).
PANDA_ARM_ACTUATORS: tuple[str, ...] = tuple(f"actuator{i}" for i in range(1, 8))
PANDA_LINK_BODIES: tuple[str, ...] = (
    *(f"link{i}" for i in range(8)),
    "hand",
    "left_finger",
    "right_finger",
)
#: Per-joint velocity limits (rad/s), Franka datasheet ("Robot and interface specifications").
PANDA_QVEL_LIMIT = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
#: Per-joint acceleration limits (rad/s^2), Franka datasheet.
PANDA_QACC_LIMIT = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)


def _how_to_fix() -> str:
    root = os.environ.get("MENAGERIE_ROOT")
    if root:
        return (
            f"MENAGERIE_ROOT={root!r} is set but holds no usable {PANDA_ROBOT}/: point it at a "
            f"folder that contains {PANDA_ROBOT}/panda.xml (for example ../shared/menagerie)."
        )
    return (
        "mujoco-menagerie could not download it (no internet?). Offline, set MENAGERIE_ROOT to a "
        f"local copy that contains {PANDA_ROBOT}/, e.g. "
        'export MENAGERIE_ROOT="$(cd ../shared/menagerie && pwd)"'
    )


def load_panda_spec() -> mujoco.MjSpec:
    """Return an editable MjSpec of the Panda with its hand.

    Raises:
        ModelResolutionError: the package is missing or the model cannot be resolved.
    """
    try:
        import mujoco_menagerie
    except ImportError as exc:  # pragma: no cover - dependency is declared
        raise ModelResolutionError(
            "The Panda needs the 'mujoco-menagerie' package: pip install mujoco-menagerie"
        ) from exc
    try:
        robot = mujoco_menagerie.get(PANDA_ROBOT)
        return robot.spec(PANDA_ENTRY)
    except Exception as exc:
        raise ModelResolutionError(
            f"Could not resolve the Panda ({PANDA_ROBOT}/{PANDA_ENTRY}): {exc}. {_how_to_fix()}"
        ) from exc


def panda_path() -> str:
    """Folder the Panda resolves to (raises ModelResolutionError when it does not)."""
    import mujoco_menagerie

    try:
        return str(mujoco_menagerie.get(PANDA_ROBOT).path())
    except Exception as exc:
        raise ModelResolutionError(f"Could not resolve the Panda: {exc}. {_how_to_fix()}") from exc
