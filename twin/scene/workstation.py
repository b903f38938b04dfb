"""The workstation scene: table and props (assets/mjcf), the Menagerie Panda and MyoArm.

Composed with MjSpec from four models kept as data:
``assets/mjcf/workstation/workstation.xml`` (furniture, props, mount sites), the Panda
from ``mujoco-menagerie`` (attached at ``robot_mount`` with prefix ``robot/``) and MyoArm
from ``myo-sim`` (attached with prefix ``human/`` so that the torso frame lies above the
world origin, facing +X). What the user wears comes in as attachments from the layers
above (the FMG device's 32 FSR sites: :func:`twin.fmg.layout.attach_fmg_device`).

Frames (all right-handed, Z up):

- world: on the floor below the torso frame; X from the user towards the robot, Y to the
  user's left.
- table: site ``table_frame`` on the table top below the robot base.
- robot base: the Panda's ``link0`` (site ``robot_mount``), yawed 180 degrees to face the user.
- torso: origin at MyoArm's ``torso`` (thorax) body, axes parallel to the world's. The
  torso is fixed and upright, so torso-frame and world directions coincide.
- shoulder: origin at the right glenohumeral centre (``humerus_r`` body origin), axes
  parallel to the torso frame. The paper's labels are elbow and wrist in this frame.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np

from twin.body import myoarm as human_model
from twin.paths import MJCF_DIR
from twin.scene import robot as robot_model

WORKSTATION_XML = MJCF_DIR / "workstation" / "workstation.xml"
HUMAN_PREFIX = "human/"
ROBOT_PREFIX = "robot/"
#: Where the torso frame sits in the world: above the origin, seated height.
TORSO_POS_WORLD = np.array([0.0, 0.0, 0.73])
#: MyoArm faces -Y in its own frame; a +90 degree yaw makes it face +X.
HUMAN_YAW_RAD = np.pi / 2
#: Physics runs at 500 Hz, decisions at 100 Hz (5 substeps per control tick).
PHYSICS_DT_S = 0.002
CONTROL_DT_S = 0.01

#: Contact bits: MyoArm's collision geoms have contype 1, conaffinity 0; the Panda's get
#: contype 2, conaffinity 1, so the robot touches the human and nothing touches itself.
ROBOT_CONTYPE = 2
ROBOT_CONAFFINITY = 1

#: Something worn by the human, added to the composed spec: called with the spec and the
#: human's name prefix (the FMG device is one: :func:`twin.fmg.layout.attach_fmg_device`).
Attachment = Callable[[mujoco.MjSpec, str], object]


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def _myoarm_torso_offset(arm_spec: mujoco.MjSpec) -> np.ndarray:
    """Position of MyoArm's torso body in MyoArm's own world, at qpos0."""
    model = human_model.compile_quietly(arm_spec.copy())
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    return data.xpos[model.body("torso").id].copy()


def build_workstation_spec(
    muscles: bool = True, attachments: Sequence[Attachment] = ()
) -> mujoco.MjSpec:
    """Compose the workstation: furniture + Panda + MyoArm (+ what the user wears), as an
    uncompiled MjSpec.

    Args:
        muscles: keep MyoArm's 63 muscles and their tendons. The scene's human is driven
            kinematically, so its muscles never act there (the FMG model evaluates them on a
            standalone MyoArm); ``False`` drops them, with their 1,169 path sites and the
            arm's self-contact pairs, turns the girdle equalities off (kept as data), lifts
            the human's joint limits and starts its kinematic trees asleep: about three
            times the simulation speed (``benchmarks/scene.py``).
        attachments: what the human wears, added after MyoArm is placed (the FMG device's
            sites, for example); the scene itself knows nothing of them.

    Raises:
        ModelResolutionError: the Panda or MyoArm cannot be resolved.
    """
    spec = mujoco.MjSpec.from_file(str(WORKSTATION_XML))

    panda = robot_model.load_panda_spec()
    for body in panda.bodies:
        # The Franka controller compensates gravity; so do we (passive gravcomp force).
        body.gravcomp = 1.0
    for geom in panda.geoms:
        # No self-contact: the task's path is planned clear of it, and the Menagerie hulls
        # of link5 and the hand overlap by 0.4 mm at home, a standing contact that pushed
        # the arm and cost half of every physics step.
        if geom.contype or geom.conaffinity:
            geom.contype, geom.conaffinity = ROBOT_CONTYPE, ROBOT_CONAFFINITY
    spec.attach(panda, prefix=ROBOT_PREFIX, site=spec.site("robot_mount"))

    arm = human_model.strip_room(human_model.myoarm_spec())
    if not muscles:
        # MyoArm's own sites are its muscles' path points: kept only with the muscles
        # (their kinematics was a quarter of a step).
        arm = human_model.without_muscles(arm)
    torso_in_arm = _myoarm_torso_offset(arm)
    quat = _yaw_quat(HUMAN_YAW_RAD)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    frame_pos = TORSO_POS_WORLD - rot.reshape(3, 3) @ torso_in_arm
    frame = spec.worldbody.add_frame(pos=frame_pos, quat=quat)
    spec.attach(arm, prefix=HUMAN_PREFIX, frame=frame)
    for attach in attachments:
        attach(spec, HUMAN_PREFIX)
    # The human is kinematic (qpos written every step): gravity and muscles must not move it.
    for body in spec.bodies:
        if body.name.startswith(HUMAN_PREFIX):
            body.gravcomp = 1.0
    if not muscles:
        for eq in spec.equalities:
            if eq.name.startswith(HUMAN_PREFIX):
                eq.active = False  # kept as data: the kinematic drive applies the couplings
        for joint in spec.joints:
            if joint.name.startswith(HUMAN_PREFIX):
                # The drive writes in-range angles; a limit row per joint in the solver
                # would only cost time (``jnt_range`` keeps the range as data).
                joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        # The human's kinematic trees start asleep: MuJoCo still computes their poses from
        # the qpos the drive writes, but skips their dynamics (38 DoFs, two fifths of a
        # step). A contact with the robot wakes them, and the drive zeroes their velocity
        # either way, so the robot moves exactly as with the human awake.
        for body in _kinematic_tree_roots(spec, HUMAN_PREFIX):
            body.sleep = mujoco.mjtSleepPolicy.mjSLEEP_INIT
        spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
    spec.option.timestep = PHYSICS_DT_S
    return spec


def _kinematic_tree_roots(spec: mujoco.MjSpec, prefix: str) -> list[mujoco.MjsBody]:
    """The bodies named ``prefix...`` that carry joints and hang from the world through
    jointless bodies only: the roots of the kinematic trees MuJoCo can put to sleep."""

    def hangs_from_world(body: mujoco.MjsBody) -> bool:
        parent = body.parent
        while parent.name != "world":
            if parent.joints:
                return False
            parent = parent.parent
        return True

    return [
        body
        for body in spec.bodies
        if body.name.startswith(prefix) and body.joints and hangs_from_world(body)
    ]


@dataclass(frozen=True)
class ArmGeoms:
    """Collision geom ids of the human arm and of the robot, for distance and contact."""

    upper_arm: tuple[int, ...]
    forearm: tuple[int, ...]
    hand: tuple[int, ...]
    robot: tuple[int, ...]

    @property
    def human(self) -> tuple[int, ...]:
        return self.upper_arm + self.forearm + self.hand


class Workstation:
    """A compiled workstation model with the indices every stage needs.

    Args:
        muscles: see :func:`build_workstation_spec`.
        spec: an uncompiled spec; built with :func:`build_workstation_spec` when omitted.
        attachments: see :func:`build_workstation_spec` (ignored when ``spec`` is given).
    """

    def __init__(
        self,
        muscles: bool = True,
        spec: mujoco.MjSpec | None = None,
        attachments: Sequence[Attachment] = (),
    ) -> None:
        self.spec = spec if spec is not None else build_workstation_spec(muscles, attachments)
        self.model = human_model.compile_quietly(self.spec)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.robot_joint_ids = np.array(
            [m.joint(ROBOT_PREFIX + j).id for j in robot_model.PANDA_ARM_JOINTS]
        )
        self.robot_qpos_adr = m.jnt_qposadr[self.robot_joint_ids]
        self.robot_dof_adr = m.jnt_dofadr[self.robot_joint_ids]
        self.robot_actuator_ids = np.array(
            [m.actuator(ROBOT_PREFIX + a).id for a in robot_model.PANDA_ARM_ACTUATORS]
        )
        self.gripper_actuator_id = m.actuator(ROBOT_PREFIX + "actuator8").id
        self.ee_site_id = m.site(ROBOT_PREFIX + "ee_site").id
        human_joint_ids = [j for j in range(m.njnt) if m.joint(j).name.startswith(HUMAN_PREFIX)]
        self.human_qpos_adr = m.jnt_qposadr[human_joint_ids]
        self.human_dof_adr = m.jnt_dofadr[human_joint_ids]
        self.arm_joint_qpos_adr = np.array(
            [m.jnt_qposadr[m.joint(HUMAN_PREFIX + j).id] for j in human_model.ARM_JOINTS]
        )
        self.couplings = human_model.joint_couplings(m, HUMAN_PREFIX)
        self.shoulder_body_id = m.body(HUMAN_PREFIX + human_model.SHOULDER_BODY).id
        self.elbow_body_id = m.body(HUMAN_PREFIX + human_model.ELBOW_BODY).id
        self.wrist_body_id = m.body(HUMAN_PREFIX + human_model.WRIST_BODY).id
        self.torso_body_id = m.body(HUMAN_PREFIX + "torso").id
        self.human_muscles = [
            m.actuator(i).name[len(HUMAN_PREFIX) :]
            for i in range(m.nu)
            if m.actuator(i).name.startswith(HUMAN_PREFIX)
        ]
        self.reset()

    def reset(self) -> None:
        """Robot at its home keyframe, human at rest (arm hanging)."""
        mujoco.mj_resetData(self.model, self.data)
        home = self.robot_home_qpos
        self.data.qpos[self.robot_qpos_adr] = home
        self.data.ctrl[self.robot_actuator_ids] = home
        self.data.ctrl[self.gripper_actuator_id] = 255.0
        self.set_human_arm(np.zeros(len(human_model.ARM_JOINTS)))
        mujoco.mj_forward(self.model, self.data)

    @cached_property
    def robot_home_qpos(self) -> np.ndarray:
        # Menagerie's "home" keyframe for the 7 arm joints.
        return np.array([0.0, 0.0, 0.0, -1.57079, 0.0, 1.57079, -0.7853])

    def human_qpos(self, arm_q: np.ndarray) -> np.ndarray:
        """The human's qpos values (at ``human_qpos_adr``) for independent arm angles."""
        qpos = self.model.qpos0.copy()
        qpos[self.arm_joint_qpos_adr] = arm_q
        human_model.apply_couplings(self.couplings, qpos)
        return qpos[self.human_qpos_adr]

    def write_human_qpos(self, human_qpos: np.ndarray, data: mujoco.MjData | None = None) -> None:
        """Write precomputed human joint values and zero their velocities (kinematic drive)."""
        d = self.data if data is None else data
        d.qpos[self.human_qpos_adr] = human_qpos
        d.qvel[self.human_dof_adr] = 0.0

    def set_human_arm(self, arm_q: np.ndarray, data: mujoco.MjData | None = None) -> None:
        """Write the human's independent arm joints (order of ``ARM_JOINTS``) and fill the
        coupled shoulder-girdle joints; velocities are zeroed (kinematic drive)."""
        self.write_human_qpos(self.human_qpos(arm_q), data)

    # --- geometry --------------------------------------------------------------------

    @cached_property
    def arm_geoms(self) -> ArmGeoms:
        m = self.model
        hand_names = set(human_model.hand_bodies(m, HUMAN_PREFIX))

        def collision_geoms(bodies: set[str], prefix: str) -> tuple[int, ...]:
            return tuple(
                g
                for g in range(m.ngeom)
                if m.geom_contype[g] | m.geom_conaffinity[g]
                and m.body(m.geom_bodyid[g]).name.startswith(prefix)
                and m.body(m.geom_bodyid[g]).name[len(prefix) :] in bodies
            )

        return ArmGeoms(
            upper_arm=collision_geoms(set(human_model.UPPER_ARM_BODIES), HUMAN_PREFIX),
            forearm=collision_geoms(set(human_model.FOREARM_BODIES), HUMAN_PREFIX),
            hand=collision_geoms(hand_names, HUMAN_PREFIX),
            robot=collision_geoms(set(robot_model.PANDA_LINK_BODIES), ROBOT_PREFIX),
        )

    # --- frames ----------------------------------------------------------------------

    def robot_base_pos(self) -> np.ndarray:
        return self.data.xpos[self.model.body(ROBOT_PREFIX + "link0").id].copy()

    def torso_pos(self) -> np.ndarray:
        return self.data.xpos[self.torso_body_id].copy()

    def shoulder_pos(self) -> np.ndarray:
        return self.data.xpos[self.shoulder_body_id].copy()

    def elbow_pos(self) -> np.ndarray:
        return self.data.xpos[self.elbow_body_id].copy()

    def wrist_pos(self) -> np.ndarray:
        return self.data.xpos[self.wrist_body_id].copy()

    def ee_pos(self) -> np.ndarray:
        return self.data.site_xpos[self.ee_site_id].copy()

    def robot_to_user_m(self) -> float:
        """Horizontal distance from the robot base to the user's torso frame."""
        delta = self.robot_base_pos() - self.torso_pos()
        return float(np.hypot(delta[0], delta[1]))
