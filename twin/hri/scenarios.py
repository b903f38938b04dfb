"""Trial scenarios after the paper's HRI demonstration, generated from a seed.

- ``blocking`` (session 1): the user deliberately reaches into the robot's path in front of
  them, holds the arm there, and withdraws.
- ``natural`` (session 2): the user picks up a tool or object on the table and puts it
  down elsewhere, crossing the robot's path on the way or not.
- ``mocap``: a real recording (Vicon, the ``hri_animations`` set of
  :mod:`twin.mocap.store`: pick-and-place beside a robot and hand-overs), retargeted onto
  MyoArm, entered from rest and left back to rest; the seed picks the take and where in
  it the trial starts.

Each trial motion starts with a rest of :data:`PREROLL_S` seconds during which the robot
waits: the streaming estimator needs a full 128-sample window before its first estimate.
Targets are wrist positions in the world frame, solved to joint angles on the scene's
MyoArm and joined by minimum-jerk segments timed from a sampled peak wrist speed.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin import seeds
from twin.body.motion import ArmMotion
from twin.errors import IKError, InputFormatError
from twin.scene.drive import REST_ARM_Q_RAD, human_wrist_ik, min_jerk_motion
from twin.scene.workstation import Workstation

SCENARIOS = ("blocking", "natural", "mocap")
PREROLL_S = 1.5
RATE_HZ = 100.0
#: Wrist targets above the table top for grasping props (m).
GRASP_HEIGHT_M = 0.80
#: Where props may lie and be put down (world x, y), the user's reachable half of the table.
#: (Each was checked with MyoArm's IK: at least 8 of 9 points within 4 cm are in reach.)
TABLE_SPOTS_XY = np.array(
    [[0.26, -0.42], [0.34, -0.25], [0.28, -0.20], [0.34, 0.00], [0.30, 0.10], [0.32, 0.12]]
)


@dataclass(frozen=True)
class ScenarioMotion:
    """A trial's human motion and how it was made."""

    motion: ArmMotion
    scenario: str
    seed: int
    description: str


def _segment_time(rng: np.random.Generator, distance_m: float) -> float:
    # Minimum-jerk peak speed is 1.875 x the mean speed; sample a human peak wrist speed.
    peak = rng.uniform(0.7, 1.5)
    return max(0.45, 1.875 * distance_m / peak)


class _MotionBuilder:
    """Accumulates joint keyframes with durations and co-contraction levels."""

    def __init__(self, ws: Workstation, rng: np.random.Generator) -> None:
        self.ws, self.rng = ws, rng
        self.keys = [REST_ARM_Q_RAD.copy()]
        self.wrists: list[np.ndarray | None] = [None]
        self.durations: list[float] = []
        self.cocon: list[float] = [rng.uniform(0.05, 0.2)]

    def hold(self, seconds: float, cocon: float) -> None:
        self.keys.append(self.keys[-1].copy())
        self.wrists.append(self.wrists[-1])
        self.durations.append(seconds)
        self.cocon.append(cocon)

    def move_to(self, wrist_target: np.ndarray, cocon: float, name: str) -> None:
        q = human_wrist_ik(self.ws, wrist_target, q_seed=None, name=name)
        previous = self.wrists[-1] if self.wrists[-1] is not None else self._rest_wrist()
        self.keys.append(q)
        self.wrists.append(np.asarray(wrist_target))
        self.durations.append(
            _segment_time(self.rng, float(np.linalg.norm(wrist_target - previous)))
        )
        self.cocon.append(cocon)

    def rest(self, cocon: float) -> None:
        previous = self.wrists[-1] if self.wrists[-1] is not None else self._rest_wrist()
        self.keys.append(REST_ARM_Q_RAD.copy())
        self.wrists.append(None)
        self.durations.append(
            _segment_time(self.rng, float(np.linalg.norm(self._rest_wrist() - previous)))
        )
        self.cocon.append(cocon)

    def _rest_wrist(self) -> np.ndarray:
        import mujoco

        d = mujoco.MjData(self.ws.model)
        self.ws.set_human_arm(REST_ARM_Q_RAD, d)
        mujoco.mj_kinematics(self.ws.model, d)
        return d.xpos[self.ws.wrist_body_id].copy()

    def build(self, source: dict) -> ArmMotion:
        return min_jerk_motion(self.keys, self.durations, RATE_HZ, self.cocon, source)


def _retry(build, rng: np.random.Generator, attempts: int = 50):
    last: IKError | None = None
    for _ in range(attempts):
        try:
            return build(rng)
        except IKError as exc:  # an unreachable sampled target: draw another
            last = exc
    raise IKError(f"no reachable scenario after {attempts} draws: {last}")


def blocking_motion(ws: Workstation, seed: int, path_cross_time_s: float) -> ScenarioMotion:
    """The user reaches into the robot's transit in front of them, holds, and withdraws.

    Args:
        ws: the workstation.
        seed: trial seed.
        path_cross_time_s: when (trial time, after the pre-roll) the robot crosses in front
            of the user; reaches are timed around it.
    """
    rng = seeds.stream(seed, "scenario")

    def build(rng: np.random.Generator) -> ScenarioMotion:
        b = _MotionBuilder(ws, rng)
        start = max(0.2, PREROLL_S + path_cross_time_s + rng.uniform(-3.0, 0.5))
        b.hold(start, b.cocon[0])
        target = np.array(
            [rng.uniform(0.38, 0.50), rng.uniform(-0.26, 0.12), rng.uniform(0.88, 1.02)]
        )
        b.move_to(target, rng.uniform(0.2, 0.5), "blocking reach")
        hold = rng.uniform(1.0, 3.5)
        b.hold(hold, rng.uniform(0.3, 0.7))
        b.rest(rng.uniform(0.05, 0.2))
        b.hold(rng.uniform(1.0, 3.0), b.cocon[-1])
        desc = f"reach to {np.round(target, 2).tolist()} at {start:.1f} s, hold {hold:.1f} s"
        return ScenarioMotion(
            b.build({"scenario": "blocking", "seed": seed}), "blocking", seed, desc
        )

    return _retry(build, rng)


def natural_motion(ws: Workstation, seed: int, path_cross_time_s: float) -> ScenarioMotion:
    """The user moves an object between two spots on the table (crossing the path or not)."""
    rng = seeds.stream(seed, "scenario")

    def build(rng: np.random.Generator) -> ScenarioMotion:
        b = _MotionBuilder(ws, rng)
        start = max(0.2, PREROLL_S + path_cross_time_s + rng.uniform(-4.0, 2.0))
        b.hold(start, b.cocon[0])
        i, j = rng.choice(len(TABLE_SPOTS_XY), size=2, replace=False)
        pick = np.array([*TABLE_SPOTS_XY[i] + rng.normal(0, 0.02, 2), GRASP_HEIGHT_M])
        place = np.array([*TABLE_SPOTS_XY[j] + rng.normal(0, 0.02, 2), GRASP_HEIGHT_M])
        b.move_to(pick, rng.uniform(0.15, 0.35), "natural pick")
        b.hold(rng.uniform(0.3, 0.8), rng.uniform(0.4, 0.8))  # grasp
        # Carry the object over the table: lift between the spots.
        via = 0.5 * (pick + place) + np.array([0.0, 0.0, rng.uniform(0.08, 0.2)])
        b.move_to(via, rng.uniform(0.3, 0.6), "natural carry")
        b.move_to(place, rng.uniform(0.3, 0.5), "natural place")
        b.hold(rng.uniform(0.3, 0.8), rng.uniform(0.2, 0.5))  # release
        b.rest(rng.uniform(0.05, 0.2))
        b.hold(rng.uniform(1.0, 3.0), b.cocon[-1])
        desc = (
            f"move object {np.round(pick[:2], 2).tolist()} -> "
            f"{np.round(place[:2], 2).tolist()} at {start:.1f} s"
        )
        return ScenarioMotion(b.build({"scenario": "natural", "seed": seed}), "natural", seed, desc)

    return _retry(build, rng)


#: The folders of the MoCap sets the ``mocap`` scenario draws its takes from.
MOCAP_TAKE_FOLDERS = ("hri_animations/PickPlaceCloseHuman", "hri_animations/HumanRobotHandover")
#: Longest stretch of a take played in one trial (s).
MOCAP_PLAY_S = 12.0


#: File endings of the recordings ``--mocap DIR`` replays (the readers of twin.mocap.load
#: pick the format from the file itself: Vicon CSV, generic arm CSV, C3D, BVH).
RECORDING_SUFFIXES = (".csv", ".c3d", ".bvh")


def mocap_takes(root: str | Path | None = None) -> list[Path]:
    """The recordings the ``mocap`` scenario draws from, in a fixed order.

    Args:
        root: a MoCap folder: the sets' root (holding ``hri_animations/``: its
            :data:`MOCAP_TAKE_FOLDERS`), or any folder of recordings (``--mocap DIR``:
            every file under it ending in :data:`RECORDING_SUFFIXES`, at any depth);
            None: the full sets through :mod:`twin.mocap.store` ($TWIN_MOCAP_DIR, else
            fetched into the user cache).

    Raises:
        InputFormatError: ``root`` or its takes are missing.
        DatasetError: the full sets cannot be had (the message says how to get them).
    """
    if root is None:
        from twin.mocap.store import mocap_store

        store = mocap_store()
        return sorted(
            store.path(rel)
            for folder in MOCAP_TAKE_FOLDERS
            for rel in store.files(folder)
            if rel.endswith(".csv")
        )
    root = Path(root)
    if not root.is_dir():
        raise InputFormatError(f"{root}: no such folder of MoCap recordings")
    if any((root / folder).is_dir() for folder in MOCAP_TAKE_FOLDERS):
        takes = sorted(p for folder in MOCAP_TAKE_FOLDERS for p in (root / folder).glob("*.csv"))
    else:
        takes = sorted(
            p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in RECORDING_SUFFIXES
        )
    if not takes:
        raise InputFormatError(
            f"{root}: no MoCap recordings ({', '.join(RECORDING_SUFFIXES)} files, or the "
            f"sets' {', '.join(MOCAP_TAKE_FOLDERS)})"
        )
    return takes


@functools.cache
def _retargeted(path: Path) -> ArmMotion:
    # Retargeting a take costs seconds; a batch worker replays each take many times.
    from twin.mocap.load import load_trajectory
    from twin.mocap.retarget import retarget

    return retarget(load_trajectory(path, split=True)).motion


def mocap_motion(
    seed: int,
    path_cross_time_s: float,
    root: str | Path | None = None,
    take_index: int | None = None,
) -> ScenarioMotion:
    """A stretch of a real recording, entered from rest and left back to rest.

    The take's shoulder-girdle offsets are not replayed (the scene drives the girdle from
    MyoArm's couplings); its 7 arm joints are, sample for sample at 100 Hz.

    Args:
        seed: trial seed: picks the take, the stretch and when it starts.
        path_cross_time_s: when the robot crosses in front of the user (trial time).
        root: the MoCap folder (see :func:`mocap_takes`).
        take_index: play take ``take_index % n`` of the ``n`` in ``root`` (a batch over a
            folder plays every take in turn); None: the seed picks one.
    """
    rng = seeds.stream(seed, "scenario")
    takes = mocap_takes(root)
    drawn = int(rng.integers(len(takes)))  # drawn either way: the other draws stay put
    path = takes[drawn if take_index is None else take_index % len(takes)]
    clip = _retargeted(path)
    n_play = min(len(clip.t_s), round(MOCAP_PLAY_S * RATE_HZ))
    first = int(rng.integers(0, len(clip.t_s) - n_play + 1))
    played = clip.arm_q_rad[first : first + n_play]
    start = max(0.2, PREROLL_S + path_cross_time_s + rng.uniform(-4.0, 0.0))
    enter_s, leave_s = rng.uniform(0.8, 1.5), rng.uniform(0.8, 1.5)
    cocon = float(rng.uniform(0.1, 0.3))  # recordings carry no muscle state
    lead_in = min_jerk_motion(
        [REST_ARM_Q_RAD, REST_ARM_Q_RAD, played[0]], [start, enter_s], RATE_HZ, cocon
    )
    lead_out = min_jerk_motion(
        [played[-1], REST_ARM_Q_RAD, REST_ARM_Q_RAD], [leave_s, 2.0], RATE_HZ, cocon
    )
    q = np.concatenate([lead_in.arm_q_rad[:-1], played, lead_out.arm_q_rad[1:]])
    desc = f"{path.parent.name}/{path.name} from {first / RATE_HZ:.1f} s at {start:.1f} s"
    motion = ArmMotion(
        t_s=np.arange(len(q)) / RATE_HZ,
        arm_q_rad=q,
        co_contraction=np.full(len(q), cocon),
        source={"scenario": "mocap", "seed": seed, "take": str(path), "first_frame": first},
    )
    return ScenarioMotion(motion, "mocap", seed, desc)


def scenario_motion(
    ws: Workstation,
    scenario: str,
    seed: int,
    path_cross_time_s: float,
    mocap_dir: str | Path | None = None,
    index: int | None = None,
) -> ScenarioMotion:
    """The human motion of one trial of ``scenario`` (one of :data:`SCENARIOS`).

    Args:
        ws: the workstation.
        scenario: the scenario.
        seed: the trial's seed.
        path_cross_time_s: when the robot crosses in front of the user (trial time).
        mocap_dir: ``mocap`` only: a folder of recordings (``--mocap DIR``), whose takes
            trial ``index`` plays in turn; None: the shipped sets, a take drawn by seed.
        index: the trial's index in its batch.
    """
    if scenario == "blocking":
        return blocking_motion(ws, seed, path_cross_time_s)
    if scenario == "natural":
        return natural_motion(ws, seed, path_cross_time_s)
    if scenario == "mocap":
        take = None if mocap_dir is None else index
        return mocap_motion(seed, path_cross_time_s, mocap_dir, take)
    raise ValueError(f"unknown scenario {scenario!r}; choose one of {SCENARIOS}")
