"""A plane-dependent scapulohumeral rhythm: how the girdle's share of arm elevation changes
with the plane of elevation.

MyoArm (after the MoBL-ARMS / Holzbaur et al. 2005 shoulder) ties the clavicle and scapula
to the humerothoracic elevation alone: linear polynomials of ``shoulder_elv_r``, from one
regression of the girdle on elevation (de Groot & Brand 2001, Clin Biomech 16:735). In vivo
the girdle moves differently in different planes. Ludewig et al. (2009, J Bone Joint Surg
Am 91:378, bone pins, 12 subjects, flexion / scapular-plane abduction / coronal abduction)
found, at 120 degrees of humerothoracic elevation, about 10 degrees more clavicular
retraction in coronal abduction than in flexion, about 10 degrees more scapular internal
rotation in flexion than in abduction, and a few degrees more scapular upward rotation in
abduction (their Figs. 2-4; the differences grow roughly in proportion to elevation). Borsa
et al. (2003, J Orthop Sports Phys Ther 33:634) report the same plane ordering.

Each term below adds ``slope * (elevation - elevation0) * (clip(plane) - PLANE_REF_RAD)``
to one girdle joint (and the opposite to its "unrotated" phantom, so that the humerus keeps
its orientation relative to the thorax and only the glenohumeral centre moves, as MyoArm's
phantoms do for its own couplings). ``PLANE_REF_RAD`` is the scapular plane, where MyoArm's
regression is taken to hold. ``twin.body.myoarm.joint_couplings`` attaches the terms to the
equality couplings, so every user of ``apply_couplings`` / ``MyoArm.full_qpos`` (the scene's
kinematic drive, the FMG body, the labels) applies the same rhythm.
"""

from __future__ import annotations

import numpy as np

#: Plane of elevation (``elv_angle_r``, rad) where MyoArm's elevation-only rhythm holds:
#: the scapular plane, about 35 degrees anterior to the coronal plane.
PLANE_REF_RAD = np.radians(35.0)
#: Plane range the terms follow (rad): coronal abduction (0) to flexion (90 degrees); beyond
#: (cross-body reaches, behind the body) they stay at the nearest end.
PLANE_RANGE_RAD = (0.0, np.radians(90.0))
_QUARTER = np.radians(90.0)
_AT_ELEVATION = np.radians(120.0)

#: joint -> (its phantom, slope in rad of joint angle per rad of elevation per rad of plane).
#: Signs in MyoArm's joint conventions: ``sternoclavicular_r2_r`` < 0 retracts the clavicle,
#: ``acromioclavicular_r2_r`` > 0 rotates the scapula internally, ``acromioclavicular_r3_r``
#: > 0 rotates it upwards (checked on the joint axes at qpos0). Differences flexion minus
#: abduction at 120 degrees elevation (Ludewig et al. 2009): retraction -10 deg (so the
#: joint angle is +10 deg), internal rotation +10 deg, upward rotation -5 deg.
PLANE_TERMS: dict[str, tuple[str, float]] = {
    "sternoclavicular_r2_r": (
        "unrotscap_r2_r",
        np.radians(10.0) / (_AT_ELEVATION * _QUARTER),
    ),
    "acromioclavicular_r2_r": (
        "unrothum_r2_r",
        np.radians(10.0) / (_AT_ELEVATION * _QUARTER),
    ),
    "acromioclavicular_r3_r": (
        "unrothum_r3_r",
        -np.radians(5.0) / (_AT_ELEVATION * _QUARTER),
    ),
}
#: The independent joints the terms read.
PLANE_JOINT = "elv_angle_r"
ELEVATION_JOINT = "shoulder_elv_r"


def plane_slopes() -> dict[str, float]:
    """Every joint with a plane term (the phantoms included) -> its slope."""
    out = {}
    for joint, (phantom, slope) in PLANE_TERMS.items():
        out[joint] = slope
        out[phantom] = -slope
    return out


def plane_factor(plane_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``clip(plane) - PLANE_REF_RAD`` and its derivative in the plane (0 where clipped)."""
    lo, hi = PLANE_RANGE_RAD
    p = np.asarray(plane_rad, dtype=float)
    inside = (p >= lo) & (p <= hi)
    return np.clip(p, lo, hi) - PLANE_REF_RAD, inside.astype(float)
