"""Body state of the replayed arm: what the FMG device model may see of the simulated body.

A standalone MyoArm (muscles included) is posed frame by frame from an
:class:`~twin.body.motion.ArmMotion`. Per frame MuJoCo computes only what the muscle and
tissue stages need: forward kinematics (body poses), tendon lengths and moment arms
(``mj_tendon`` + ``mj_transmission``, which include MyoArm's wrapping geometry) and inverse
dynamics (``mj_rne`` with the motion's accelerations). Joint velocities and accelerations
come from the joint trajectory by central differences of the full (coupled) qpos.

For the glenohumeral stability term of the force distribution, each muscle's line of action on
the humerus is read from MuJoCo's wrapped tendon paths (``wrap_xpos``, tangent points on the
wrapping surfaces included): the unit vector from the path's last point on the arm side of the
shoulder to its first point on the girdle side.

The state deliberately carries no joint centres and no labels: elbow and wrist positions
relative to the shoulder are computed elsewhere (:mod:`twin.fmg.labels`) by
:class:`~twin.body.kinematics.ArmKinematics` on its own model, never from this object.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from twin.body.motion import GIRDLE_OFFSET_JOINTS, GIRDLE_PHANTOM_JOINTS, ArmMotion
from twin.body.myoarm import MyoArm
from twin.body.rhythm import plane_factor

#: The first body of the arm side of the glenohumeral joint (its subtree moves with the humerus).
HUMERUS_ROOT_BODY = "humphant_r"


@dataclass
class BodyState:
    """Per-frame state of the simulated arm (T frames), MyoArm's own world frame.

    Attributes:
        t_s: frame times (s), (T,).
        qpos: joint positions incl. the coupled girdle joints (rad), (T, nq).
        qvel: joint velocities (rad/s), (T, nv).
        qacc: joint accelerations (rad/s^2), (T, nv).
        qfrc_required: generalised force the muscles must supply (N m), (T, nv):
            ``M qacc + c(q, qvel) + armature qacc + damping qvel`` (before projection).
        coupling_jac: d qpos / d q_independent, (T, nv, n_independent).
        actuator_length: muscle-tendon lengths (m), (T, nu).
        actuator_velocity: muscle-tendon velocities (m/s), (T, nu).
        moment: muscle moment arms d length / d qpos (m/rad), (T, nu, nv).
        xpos: body positions (m), (T, nbody, 3).
        xmat: body orientations, (T, nbody, 3, 3).
        xanchor: joint anchors in the world (m), (T, njnt, 3).
        xaxis: joint axes in the world, (T, njnt, 3).
        co_contraction: antagonist co-contraction drive in [0, 1], (T,).
        humerus_pull: unit line of action of each muscle's tension on the humerus where its
            path crosses the glenohumeral joint (zero for muscles that do not), (T, nu, 3).
    """

    t_s: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    qfrc_required: np.ndarray
    coupling_jac: np.ndarray
    actuator_length: np.ndarray
    actuator_velocity: np.ndarray
    moment: np.ndarray
    xpos: np.ndarray
    xmat: np.ndarray
    xanchor: np.ndarray
    xaxis: np.ndarray
    co_contraction: np.ndarray
    humerus_pull: np.ndarray

    def __len__(self) -> int:
        return len(self.t_s)


class MyoArmBody(MyoArm):
    """The standalone MyoArm that turns joint trajectories into :class:`BodyState`.

    Args:
        spec: an uncompiled MyoArm spec; myo-sim's default when omitted.
    """

    def __init__(self, spec: mujoco.MjSpec | None = None) -> None:
        super().__init__(spec)
        m = self.model
        coupled = {c.dependent_qpos for c in self.couplings}
        #: qpos addresses of the independent coordinates (arm joints and fingers).
        self.independent_qpos = np.array([i for i in range(m.nq) if i not in coupled])
        self._col_of = {int(q): k for k, q in enumerate(self.independent_qpos)}
        self._girdle_adr = np.array([m.jnt_qposadr[m.joint(j).id] for j in GIRDLE_OFFSET_JOINTS])
        self._phantom_adr = np.array([m.jnt_qposadr[m.joint(j).id] for j in GIRDLE_PHANTOM_JOINTS])
        mujoco.mj_kinematics(m, self.data)
        mujoco.mj_comPos(m, self.data)
        mujoco.mj_tendon(m, self.data)
        mujoco.mj_transmission(m, self.data)
        self._rownnz = self.data.moment_rownnz.copy()
        self._rowadr = self.data.moment_rowadr.copy()
        self._colind = self.data.moment_colind.copy()
        nnz = int(self._rownnz.sum())
        self._nnz = nnz
        self._rows = np.repeat(np.arange(m.nu), self._rownnz)
        self._cols = np.concatenate(
            [self._colind[a : a + n] for a, n in zip(self._rowadr, self._rownnz, strict=True)]
        )
        self._val_idx = np.concatenate(
            [np.arange(a, a + n) for a, n in zip(self._rowadr, self._rownnz, strict=True)]
        )
        self._init_crossing_tables()

    def _init_crossing_tables(self) -> None:
        """Per muscle: its tendon and, for each of its path sites in order, whether the site is
        on the arm side of the glenohumeral joint; per geom, whether it is."""
        m = self.model
        root = m.body(HUMERUS_ROOT_BODY).id
        arm_side = np.zeros(m.nbody, dtype=np.bool_)
        for b in range(m.nbody):
            c = b
            while c > 0 and c != root:
                c = int(m.body_parentid[c])
            arm_side[b] = c == root
        #: Bodies that move with the humerus (the glenohumeral joint's distal subtree).
        self.arm_side_body = arm_side
        self._tendon_of = m.actuator_trnid[:, 0].astype(np.int64)
        for t in self._tendon_of:
            kinds = m.wrap_type[m.tendon_adr[t] : m.tendon_adr[t] + m.tendon_num[t]]
            if (kinds == mujoco.mjtWrap.mjWRAP_PULLEY).any():
                raise ValueError(f"tendon {m.tendon(t).name!r} has a pulley: one path expected")
        sites = [
            [
                bool(arm_side[m.site_bodyid[m.wrap_objid[k]]])
                for k in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t])
                if m.wrap_type[k] == mujoco.mjtWrap.mjWRAP_SITE
            ]
            for t in self._tendon_of
        ]
        self._site_arm_side = np.zeros((m.nu, max(len(x) for x in sites)), dtype=np.bool_)
        for j, x in enumerate(sites):
            self._site_arm_side[j, : len(x)] = x
        self._geom_arm_side = arm_side[m.geom_bodyid].astype(np.bool_)

    @property
    def n_independent(self) -> int:
        return len(self.independent_qpos)

    def rest_motion(self, n_frames: int = 3) -> ArmMotion:
        """A still motion at MyoArm's reference pose (arm hanging), for reference values."""
        arm_q = self.model.qpos0[self.arm_qpos_adr]
        return ArmMotion(
            t_s=np.arange(n_frames) * 0.01,
            arm_q_rad=np.tile(arm_q, (n_frames, 1)),
            co_contraction=np.zeros(n_frames),
        )

    def coupling_jacobian(self, qpos: np.ndarray) -> np.ndarray:
        """d qpos / d q_independent (T, nq, n_independent) from the coupling polynomials."""
        t = qpos.shape[0]
        jac = np.zeros((t, self.model.nq, self.n_independent))
        jac[:, self.independent_qpos, np.arange(self.n_independent)] = 1.0
        for c in self.couplings:
            x = qpos[:, c.independent_qpos] - c.independent_ref
            a = c.coefficients
            dy = a[1] + x * (2 * a[2] + x * (3 * a[3] + x * 4 * a[4]))
            if c.plane_qpos >= 0:  # the plane-dependent rhythm (twin/body/rhythm.py)
                f, df = plane_factor(qpos[:, c.plane_qpos])
                dy = dy + c.plane_slope * f
                jac[:, c.dependent_qpos, self._col_of[c.plane_qpos]] += c.plane_slope * x * df
            jac[:, c.dependent_qpos, self._col_of[c.independent_qpos]] += dy
        return jac

    def state(self, motion: ArmMotion, start: int = 0, stop: int | None = None) -> BodyState:
        """Body state of frames ``start:stop`` of ``motion`` (all frames by default).

        Velocities and accelerations are central differences over the whole motion, so a
        motion cut into chunks gives the same states as in one piece.

        Args:
            motion: the joint-space motion (at least 3 frames, strictly increasing times).
            start: first frame.
            stop: one past the last frame (``len(motion)`` when omitted).
        """
        n_all = len(motion)
        if n_all < 3:
            raise ValueError(f"a motion needs at least 3 frames for accelerations, got {n_all}")
        stop = n_all if stop is None else stop
        lo, hi = max(start - 2, 0), min(stop + 2, n_all)
        t = motion.t_s[lo:hi]
        qpos = self.full_qpos(motion.arm_q_rad[lo:hi])
        if motion.girdle_offset_rad is not None:
            # Retargeting's clavicle offsets; the phantoms take the opposite (see ArmMotion).
            qpos[:, self._girdle_adr] += motion.girdle_offset_rad[lo:hi]
            qpos[:, self._phantom_adr] -= motion.girdle_offset_rad[lo:hi]
        qvel = np.gradient(qpos, t, axis=0)
        qacc = np.gradient(qvel, t, axis=0)
        sl = slice(start - lo, stop - lo)
        return self._state(t[sl], qpos[sl], qvel[sl], qacc[sl], motion.co_contraction[start:stop])

    def _state(
        self, t_s: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, qacc: np.ndarray, cc: np.ndarray
    ) -> BodyState:
        m, d = self.model, self.data
        n = len(t_s)
        rne = np.empty((n, m.nv))
        length = np.empty((n, m.nu))
        mom_vals = np.empty((n, len(d.actuator_moment)))
        xpos = np.empty((n, m.nbody, 3))
        xmat = np.empty((n, m.nbody, 9))
        xanchor = np.empty((n, m.njnt, 3))
        xaxis = np.empty((n, m.njnt, 3))
        pull = np.zeros((n, m.nu, 3))
        # Views bound once: the loop is MuJoCo-bound, keep Python's share small.
        q_v, v_v, a_v = d.qpos, d.qvel, d.qacc
        len_v, mom_v, xpos_v, xmat_v = d.actuator_length, d.actuator_moment, d.xpos, d.xmat
        kinematics, com_pos, tendon = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_tendon
        transmission, com_vel, rne_fn = mujoco.mj_transmission, mujoco.mj_comVel, mujoco.mj_rne
        wrap_xpos, wrap_obj = d.wrap_xpos.reshape(-1, 3), d.wrap_obj.reshape(-1)
        wrapadr, wrapnum = d.ten_wrapadr, d.ten_wrapnum
        tendon_of, site_side, geom_side = self._tendon_of, self._site_arm_side, self._geom_arm_side
        for k in range(n):
            q_v[:] = qpos[k]
            v_v[:] = qvel[k]
            a_v[:] = qacc[k]
            kinematics(m, d)
            com_pos(m, d)
            tendon(m, d)
            transmission(m, d)
            com_vel(m, d)
            rne_fn(m, d, 1, rne[k])
            length[k] = len_v
            mom_vals[k] = mom_v
            xpos[k] = xpos_v
            xmat[k] = xmat_v
            xanchor[k] = d.xanchor
            xaxis[k] = d.xaxis
            _humerus_pulls(
                wrap_xpos, wrap_obj, wrapadr, wrapnum, tendon_of, site_side, geom_side, pull[k]
            )
        if not np.array_equal(d.moment_colind[: self._nnz], self._colind[: self._nnz]):
            raise RuntimeError("MyoArm's moment-arm sparsity changed during the motion")
        moment = np.zeros((n, m.nu, m.nv))
        moment[:, self._rows, self._cols] = mom_vals[:, self._val_idx]
        return BodyState(
            t_s=t_s.copy(),
            qpos=qpos,
            qvel=qvel,
            qacc=qacc,
            qfrc_required=rne + m.dof_armature * qacc + m.dof_damping * qvel,
            coupling_jac=self.coupling_jacobian(qpos),
            actuator_length=length,
            actuator_velocity=(moment @ qvel[..., None])[..., 0],
            moment=moment,
            xpos=xpos,
            xmat=xmat.reshape(n, m.nbody, 3, 3),
            xanchor=xanchor,
            xaxis=xaxis,
            co_contraction=np.asarray(cc, dtype=float).copy(),
            humerus_pull=pull,
        )


@numba.njit(cache=True)
def _humerus_pulls(
    wrap_xpos: np.ndarray,
    wrap_obj: np.ndarray,
    wrapadr: np.ndarray,
    wrapnum: np.ndarray,
    tendon_of: np.ndarray,
    site_arm_side: np.ndarray,
    geom_arm_side: np.ndarray,
    out: np.ndarray,
) -> None:
    """Unit pull of each muscle on the humerus at its path's glenohumeral crossing (in ``out``).

    A tendon's path points (``wrap_xpos`` from ``wrapadr[t]``, ``wrapnum[t]`` of them) are its
    sites in order with two tangent points for every wrapping geom in contact; ``wrap_obj`` is
    -1 for a site and the geom id for a tangent point, so the k-th site point is the tendon's
    k-th site. The pull is along the first segment that joins the arm side to the girdle
    side, from its arm-side end towards the other.
    """
    for j in range(len(tendon_of)):
        t = tendon_of[j]
        adr, num = wrapadr[t], wrapnum[t]
        site_k = 0
        prev_side = False
        for p in range(num):
            obj = wrap_obj[adr + p]
            if obj < 0:
                side = site_arm_side[j, site_k]
                site_k += 1
            else:
                side = geom_arm_side[obj]
            if p > 0 and side != prev_side:
                a, b = (p - 1, p) if prev_side else (p, p - 1)  # a on the arm side
                v = wrap_xpos[adr + b] - wrap_xpos[adr + a]
                out[j] = v / max(np.sqrt((v * v).sum()), 1e-12)
                break
            prev_side = side
