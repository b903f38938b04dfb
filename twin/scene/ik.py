"""Damped least-squares inverse kinematics with MuJoCo Jacobians and joint limits.

One solver serves the Panda (site position + orientation) and the kinematic human (body
position). Joints are clamped to their ranges after every step, so a solution is always
within limits; a target the chain cannot reach ends in :class:`IKError` naming it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from twin.errors import IKError


@dataclass(frozen=True)
class IKChain:
    """The joints IK may move and the point it places.

    Attributes:
        qpos_adr: qpos addresses of the moved hinge joints.
        dof_adr: matching dof addresses (Jacobian columns).
        lower, upper: joint limits (rad).
        site_id: the site placed (-1 to use ``body_id`` instead).
        body_id: the body whose origin is placed when ``site_id`` is -1.
    """

    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    site_id: int = -1
    body_id: int = -1


def _point_pose(model: mujoco.MjModel, data: mujoco.MjData, chain: IKChain):
    if chain.site_id >= 0:
        return data.site_xpos[chain.site_id], data.site_xmat[chain.site_id]
    return data.xpos[chain.body_id], data.xmat[chain.body_id]


def _jacobian(model: mujoco.MjModel, data: mujoco.MjData, chain: IKChain):
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    if chain.site_id >= 0:
        mujoco.mj_jacSite(model, data, jacp, jacr, chain.site_id)
    else:
        mujoco.mj_jacBody(model, data, jacp, jacr, chain.body_id)
    return jacp[:, chain.dof_adr], jacr[:, chain.dof_adr]


def solve_ik(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    chain: IKChain,
    target_pos: np.ndarray,
    target_quat: np.ndarray | None = None,
    q_seed: np.ndarray | None = None,
    *,
    name: str = "target",
    pos_tol_m: float = 5e-4,
    rot_tol_rad: float = 5e-3,
    max_iters: int = 300,
    damping: float = 1e-3,
    set_qpos: Callable[[mujoco.MjData], None] | None = None,
    target_z_axis: np.ndarray | None = None,
    q_posture: np.ndarray | None = None,
    posture_weight: float = 0.1,
) -> np.ndarray:
    """Joint angles (rad) that put the chain's point at ``target_pos`` (and orientation).

    Args:
        model, data: the model and a scratch data (its qpos is overwritten).
        chain: the joints and the placed point.
        target_pos: world position (m).
        target_quat: world orientation (w, x, y, z) of the site, or None for position only.
        q_seed: start configuration of the chain's joints; the current qpos when None.
        name: what the target is called in the error message (e.g. the waypoint).
        pos_tol_m, rot_tol_rad: convergence tolerances.
        max_iters: iteration budget.
        damping: Levenberg-Marquardt damping of the normal equations.
        set_qpos: hook applied after each update (e.g. filling coupled joints).
        target_z_axis: instead of a full orientation, align the site's z axis with this
            world direction and leave the rotation about it free (a gripper pointing down).
        q_posture: a preferred configuration; redundant freedom is pulled towards it so
            that consecutive waypoints do not flip between IK branches.
        posture_weight: weight of that pull relative to the task error.

    Raises:
        IKError: the target is not reached within the tolerances (out of reach or limits).
    """
    target_pos = np.asarray(target_pos, dtype=float)
    if q_seed is not None:
        data.qpos[chain.qpos_adr] = q_seed
    q = data.qpos[chain.qpos_adr].copy()
    err_quat = np.zeros(4)
    cur_quat = np.zeros(4)
    rot_err = np.zeros(3)
    pos_err_norm = rot_err_norm = np.inf
    for _ in range(max_iters):
        data.qpos[chain.qpos_adr] = q
        if set_qpos is not None:
            set_qpos(data)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        pos, xmat = _point_pose(model, data, chain)
        pos_err = target_pos - pos
        pos_err_norm = float(np.linalg.norm(pos_err))
        jacp, jacr = _jacobian(model, data, chain)
        if target_z_axis is not None:
            # Rotating by z x z_target turns z onto z_target; rotation about z stays free.
            rot_err = np.cross(xmat.reshape(3, 3)[:, 2], target_z_axis)
            rot_err_norm = float(np.linalg.norm(rot_err))
            err, jac = np.concatenate([pos_err, rot_err]), np.vstack([jacp, jacr])
        elif target_quat is None:
            err, jac = pos_err, jacp
            rot_err_norm = 0.0
        else:
            mujoco.mju_mat2Quat(cur_quat, xmat)
            neg = np.zeros(4)
            mujoco.mju_negQuat(neg, cur_quat)
            mujoco.mju_mulQuat(err_quat, target_quat, neg)
            mujoco.mju_quat2Vel(rot_err, err_quat, 1.0)
            rot_err_norm = float(np.linalg.norm(rot_err))
            err, jac = np.concatenate([pos_err, rot_err]), np.vstack([jacp, jacr])
        if pos_err_norm < pos_tol_m and rot_err_norm < rot_tol_rad:
            return q
        hess = jac.T @ jac + damping * np.eye(len(q))
        dq = np.linalg.solve(hess, jac.T @ err)
        if q_posture is not None:
            # Posture pull projected into the task's null space: it cannot fight the target.
            null = np.eye(len(q)) - np.linalg.pinv(jac) @ jac
            dq = dq + null @ (posture_weight * (q_posture - q))
        q = np.clip(q + dq, chain.lower, chain.upper)
    raise IKError(
        f"IK could not reach {name} at {np.round(target_pos, 3).tolist()} m: residual "
        f"{pos_err_norm * 1000:.1f} mm / {np.degrees(rot_err_norm):.1f} deg after {max_iters} "
        "iterations (out of reach or against joint limits)"
    )
