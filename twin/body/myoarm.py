"""MyoArm (myo-sim): the right arm on its torso scaffold, the one wrapper every stage poses.

MyoArm has 38 joints, but the ten shoulder-girdle joints (sternoclavicular,
acromioclavicular and their "unrotated" phantoms) and ``shoulder1_r2_r`` are tied by
joint equality constraints (polynomials) to ``shoulder_elv_r`` and ``elv_angle_r``.
A kinematic drive therefore sets the independent joints and fills the coupled ones
from those polynomials, exactly as the constraint solver would at rest.

Frames (MyoArm's own, before the workstation places it): Z up, the person faces -Y,
their right is -X. The workstation rotates the human so that they face +X of the world.
"""

from __future__ import annotations

import ctypes
import functools
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import mujoco
import numpy as np

from twin.body.rhythm import ELEVATION_JOINT, PLANE_JOINT, plane_factor, plane_slopes
from twin.errors import ModelResolutionError

MYOARM_MODEL_NAME = "myoarm_r"

#: The joints a kinematic drive sets; the others follow through equality constraints.
ARM_JOINTS: tuple[str, ...] = (
    "elv_angle_r",  # plane of elevation
    "shoulder_elv_r",  # elevation
    "shoulder_rot_r",  # axial rotation of the humerus
    "elbow_flexion_r",
    "pro_sup_r",  # forearm pronation/supination
    "deviation_r",  # wrist radial/ulnar deviation
    "flexion_r",  # wrist flexion/extension
)

#: The MyoArm model's range of each of ARM_JOINTS (rad), as its ``jnt_range`` gives them
#: (tests/test_body_myoarm_ranges.py checks they still match the model).
ARM_RANGE_RAD: tuple[tuple[float, float], ...] = (
    (-1.658, 2.269),
    (0.0, 3.142),
    (-1.571, 2.094),
    (0.0, 2.269),
    (-1.5708, 1.5708),
    (-0.174533, 0.436332),
    (-0.785398, 0.785398),
)

#: Bodies that make up the upper arm, forearm and hand (for clearance and contact).
UPPER_ARM_BODIES: tuple[str, ...] = ("humerus_r",)
FOREARM_BODIES: tuple[str, ...] = ("ulna_r", "radius_r")
#: The hand is everything distal of the radius; found by walking the tree.
HAND_ROOT_BODY = "lunate_r"

#: Body whose origin is the glenohumeral joint centre (the paper's shoulder point).
SHOULDER_BODY = "humerus_r"
#: Body whose origin is the elbow joint centre (humero-ulnar axis).
ELBOW_BODY = "ulna_r"
#: Body whose origin is the wrist joint centre (radiocarpal).
WRIST_BODY = "lunate_r"


_EMPTY_PREFIX_WARNING = "Attaching a spec with an empty prefix"


@contextmanager
def _without_empty_prefix_warning() -> Iterator[None]:
    """myo-sim attaches its fragments with an empty prefix; MuJoCo then warns (to stderr and
    MUJOCO_LOG.TXT) on every compile. The warning is harmless here; other warnings pass on."""
    previous = mujoco.get_mju_user_warning()

    def handler(message: str) -> None:
        if _EMPTY_PREFIX_WARNING not in message:
            warnings.warn(f"MuJoCo: {message}", RuntimeWarning, stacklevel=2)

    mujoco.set_mju_user_warning(handler)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=_EMPTY_PREFIX_WARNING)
            yield
    finally:
        mujoco.set_mju_user_warning(previous)


def compile_quietly(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile a spec holding MyoArm, hiding myo-sim's harmless empty-prefix warning."""
    with _without_empty_prefix_warning():
        return spec.compile()


def load_myoarm_spec() -> mujoco.MjSpec:
    """Return an editable MjSpec of MyoArm (right arm + torso scaffold) from myo-sim.

    Raises:
        ModelResolutionError: myo-sim is missing or cannot build the model.
    """
    try:
        import myo_sim
    except ImportError as exc:  # pragma: no cover - dependency is declared
        raise ModelResolutionError(
            "MyoArm needs the 'myo-sim' package: pip install 'myo-sim==0.2.3'"
        ) from exc
    with _without_empty_prefix_warning():
        try:
            return myo_sim.load_spec(MYOARM_MODEL_NAME)
        except Exception as exc:
            raise ModelResolutionError(
                f"myo-sim could not build {MYOARM_MODEL_NAME!r}: {exc}. "
                "Reinstall it with: pip install --force-reinstall 'myo-sim==0.2.3'"
            ) from exc


@functools.cache
def _myoarm_template() -> mujoco.MjSpec:
    return load_myoarm_spec()


def myoarm_spec() -> mujoco.MjSpec:
    """A fresh copy of myo-sim's MyoArm spec (parsed once per process: parsing takes seconds)."""
    return _myoarm_template().copy()


#: The XML sections :func:`without_muscles` removes whole: the muscles and their tendons.
_MUSCLE_SECTIONS = ("actuator", "tendon")


@contextmanager
def _full_xml_precision() -> Iterator[None]:
    """MuJoCo's XML writer at 17 significant digits (6 by default), so that a spec's XML
    round trip gives back every double. The setting is not in the Python bindings, so it
    is reached in the loaded MuJoCo library."""
    libs = sorted(Path(mujoco.__file__).parent.glob("libmujoco*"))
    lib = ctypes.CDLL(str(libs[0])) if libs else None
    get = getattr(lib, "_mjPRIVATE__get_xml_precision", None)
    set_ = getattr(lib, "_mjPRIVATE__set_xml_precision", None)
    if get is None or set_ is None:  # pragma: no cover - both are in the pinned mujoco 4.0
        raise RuntimeError(
            f"mujoco {mujoco.__version__}: no XML precision setting in its library "
            f"({libs[0] if libs else 'libmujoco* not found'})"
        )
    before = get()
    set_(17)
    try:
        yield
    finally:
        set_(before)


def without_muscles(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """A copy of a MyoArm spec without its muscles, tendons, sites and contact pairs (the
    body tree, geoms, joints, equalities and contact excludes stay).

    Done on the spec's XML: ``MjSpec.delete`` takes ~10 ms an element here, and MyoArm has
    1,169 sites, so deleting them one by one took 10-20 s of every scene build.
    """
    with _full_xml_precision():
        root = ElementTree.fromstring(spec.to_xml())
    for tag in _MUSCLE_SECTIONS:
        for section in root.findall(tag):
            root.remove(section)
    for contact in root.findall("contact"):
        for pair in contact.findall("pair"):
            contact.remove(pair)
    worldbody = root.find("worldbody")
    if worldbody is not None:
        for parent in list(worldbody.iter()):  # a snapshot: the loop removes elements
            for site in parent.findall("site"):
                parent.remove(site)
    with _without_empty_prefix_warning():
        stripped = mujoco.MjSpec.from_string(ElementTree.tostring(root, encoding="unicode"))
    # The XML writer drops ``balanceinertia``.
    stripped.compiler.balanceinertia = spec.compiler.balanceinertia
    return stripped


def strip_room(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """Remove myo-sim's own room (floor, walls, props, lights, cameras) from a MyoArm spec,
    keeping only the body tree, so that it can be placed in another scene."""
    for element in [*spec.worldbody.geoms, *spec.worldbody.lights, *spec.worldbody.cameras]:
        spec.delete(element)
    return spec


@dataclass(frozen=True)
class JointCoupling:
    """One joint equality: ``q[dep] - q0[dep] = poly(q[ind] - q0[ind])``.

    Attributes:
        dependent_qpos: qpos address of the driven (dependent) joint.
        independent_qpos: qpos address of the driving joint.
        dependent_ref: qpos0 of the dependent joint.
        independent_ref: qpos0 of the independent joint.
        coefficients: polynomial coefficients a0..a4 (MuJoCo ``polycoef``).
        plane_qpos: qpos address of the plane of elevation when the coupling has a
            plane-dependent term (:mod:`twin.body.rhythm`), else -1.
        plane_slope: that term's slope: ``+ plane_slope * x * plane_factor(q[plane])`` with
            ``x = q[ind] - q0[ind]`` (the independent joint is then the elevation).
    """

    dependent_qpos: int
    independent_qpos: int
    dependent_ref: float
    independent_ref: float
    coefficients: np.ndarray
    plane_qpos: int = -1
    plane_slope: float = 0.0


def joint_couplings(model: mujoco.MjModel, prefix: str = "") -> list[JointCoupling]:
    """Return the joint-equality couplings whose joints carry ``prefix`` (active or not:
    a kinematic scene keeps them as data and applies them itself).

    Args:
        model: a compiled model containing MyoArm (possibly attached with a prefix).
        prefix: name prefix of the human's joints in ``model``.
    """
    couplings = []
    slopes = plane_slopes()
    plane_adr = elev_adr = -1
    try:
        plane_adr = int(model.jnt_qposadr[model.joint(prefix + PLANE_JOINT).id])
        elev_adr = int(model.jnt_qposadr[model.joint(prefix + ELEVATION_JOINT).id])
    except KeyError:
        pass  # not a MyoArm shoulder: no plane terms
    for i in range(model.neq):
        if model.eq_type[i] != mujoco.mjtEq.mjEQ_JOINT:
            continue
        j1, j2 = int(model.eq_obj1id[i]), int(model.eq_obj2id[i])
        if not model.joint(j1).name.startswith(prefix) or j2 < 0:
            continue
        a1, a2 = int(model.jnt_qposadr[j1]), int(model.jnt_qposadr[j2])
        slope = slopes.get(model.joint(j1).name[len(prefix) :], 0.0)
        with_plane = slope != 0.0 and a2 == elev_adr and plane_adr >= 0
        couplings.append(
            JointCoupling(
                dependent_qpos=a1,
                independent_qpos=a2,
                dependent_ref=float(model.qpos0[a1]),
                independent_ref=float(model.qpos0[a2]),
                coefficients=np.array(model.eq_data[i][:5], dtype=float),
                plane_qpos=plane_adr if with_plane else -1,
                plane_slope=slope if with_plane else 0.0,
            )
        )
    return couplings


def apply_couplings(couplings: list[JointCoupling], qpos: np.ndarray) -> None:
    """Fill the dependent joints of ``qpos`` (..., nq) in place from the independent ones."""
    if not couplings:
        return
    dep = np.array([c.dependent_qpos for c in couplings])
    ind = np.array([c.independent_qpos for c in couplings])
    x = qpos[..., ind] - np.array([c.independent_ref for c in couplings])
    a = np.array([c.coefficients for c in couplings])  # (K, 5)
    y = a[:, 0] + x * (a[:, 1] + x * (a[:, 2] + x * (a[:, 3] + x * a[:, 4])))
    # The plane-dependent scapulohumeral rhythm (twin/body/rhythm.py).
    slope = np.array([c.plane_slope for c in couplings])
    if slope.any():
        plane = np.array([max(c.plane_qpos, 0) for c in couplings])
        y = y + slope * x * plane_factor(qpos[..., plane])[0]
    qpos[..., dep] = np.array([c.dependent_ref for c in couplings]) + y


def hand_bodies(model: mujoco.MjModel, prefix: str = "") -> tuple[str, ...]:
    """Names (without prefix) of the hand: the wrist body and all its descendants."""
    root = model.body(prefix + HAND_ROOT_BODY).id
    names = []
    for b in range(model.nbody):
        a = b
        while a > 0 and a != root:
            a = int(model.body_parentid[a])
        if a == root:
            names.append(model.body(b).name[len(prefix) :])
    return tuple(names)


class MyoArm:
    """A standalone MyoArm (muscles included) posed by its independent arm joints.

    The base of :class:`twin.body.kinematics.ArmKinematics` (joint centres) and
    :class:`twin.fmg.body.MyoArmBody` (the state the FMG model sees): one compiled model, the
    arm joints' addresses and ranges, and the girdle couplings that fill the rest of qpos.

    Args:
        spec: an uncompiled MyoArm spec (scaled, for example); myo-sim's default when omitted.
    """

    def __init__(self, spec: mujoco.MjSpec | None = None) -> None:
        self.spec = spec if spec is not None else myoarm_spec()
        self.model = compile_quietly(self.spec)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.arm_qpos_adr = np.array([m.jnt_qposadr[m.joint(j).id] for j in ARM_JOINTS])
        self.arm_range_rad = np.array([m.jnt_range[m.joint(j).id] for j in ARM_JOINTS])
        self.couplings = joint_couplings(m)

    def full_qpos(self, arm_q_rad: np.ndarray) -> np.ndarray:
        """qpos (..., nq) with the arm joints set and the coupled girdle joints filled."""
        arm_q_rad = np.asarray(arm_q_rad, dtype=float)
        qpos = np.broadcast_to(self.model.qpos0, (*arm_q_rad.shape[:-1], self.model.nq)).copy()
        qpos[..., self.arm_qpos_adr] = arm_q_rad
        apply_couplings(self.couplings, qpos)
        return qpos
