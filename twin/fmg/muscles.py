"""Muscle states from the body state: static optimisation over MyoArm's 63 muscles.

Inverse dynamics gives the generalised force the muscles must supply
(:attr:`BodyState.qfrc_required`). Projected onto the seven independent arm coordinates
with the girdle-coupling Jacobian ``C`` (the constraint forces of the couplings do no
virtual work along ``C``, so they drop out; the finger joints, which carry only their own
weight, are left to their passive structures), the balance reads, with MuJoCo's muscle model
(``force = -(gain * a + bias)`` with gain ``F0 FL(L) FV(V)`` and bias ``F0 FP(L)``):

    A a = b,  A = -C^T R^T diag(g),  b = C^T qfrc_required + C^T R^T p

Activations solve ``min |a - a0|^2 + w |A a - b|^2`` subject to ``0 <= a <= 1``. The prior
``a0 = tone + co_contraction * cc_level`` raises agonists and antagonists together while
the torque term keeps the net moments; a co-contraction input therefore raises the
antagonist activation without moving the arm. The bounds are handled by a batched
active-set iteration (solve, clamp the muscles that left the box, re-solve with them fixed).

Glenohumeral stability (after Dickerson, Chaffin & Hughes 2007 and Steenbrink et al. 2009,
who constrain the joint reaction to point into the glenoid): the humeral head stays seated
only while the load it puts on the glenoid points into the fossa, which is the rotator cuff's
work. The load on the glenoid ``J = sum_j F_j u_j + M g`` (u_j each muscle's line of action on
the humerus, M the arm's mass) must lie in a pyramid around the fossa's inward normal; its
four faces are linear in the activations and join the active set as inequality rows.

MyoArm has no trapezius. Two proxy muscles (upper and middle trapezius) get straight-line
paths between fixed anatomical points on the torso and the clavicle/scapula (their lengths
follow the girdle kinematics). Their activations meet a share of the girdle's own torque
demand: the generalised force the sternoclavicular and acromioclavicular joints still need
after MyoArm's muscles (what holds the girdle on its rhythm), with their moment arms on
those joints from the geometry (see docs/fmg-model.md).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import mujoco
import numpy as np

from twin.body.myoarm import ARM_JOINTS
from twin.fmg.body import BodyState, MyoArmBody
from twin.fmg.layout import mesh_vertices

#: Resting muscle tone (fraction of maximal activation); Basmajian & De Luca (1985) report
#: near-silent EMG at rest, a few percent of MVC is the usual floor in musculoskeletal models.
TONE = 0.02
#: Activation added to every arm muscle at full co-contraction (co_contraction = 1).
CO_CONTRACTION_LEVEL = 0.35
#: Weight of the torque residual against activation deviations, 1/(N m)^2.
TORQUE_WEIGHT = 100.0
ACTIVE_SET_ITERATIONS = 5
#: Glenohumeral stability ratios (shear the fossa holds per unit compression) along its
#: anterior-posterior and superior-inferior axes: concavity-compression measurements give
#: about 0.3-0.5 and 0.5-0.6 (Lippitt et al. 1993, J Shoulder Elbow Surg 2:27; Halder et al.
#: 2001, J Orthop Res 19:206).
GLENOID_STABILITY_RATIO = (0.4, 0.6)
#: Weight (N^-2) of a violated stability row once it joins the balance as an equality.
GH_STABILITY_WEIGHT = 1e-3
#: Glenoid fossa on MyoArm's scapula mesh: its vertices within this distance of the
#: glenohumeral centre and at least GLENOID_MEDIAL_M medial of it (the acromion and coracoid,
#: above the head, are excluded by the second test).
GLENOID_RADIUS_M = 0.040
GLENOID_MEDIAL_M = 0.010

#: Proxy muscles MyoArm lacks: name -> (origin body, origin point in MyoArm's world at qpos0,
#: insertion body, insertion point at qpos0, max isometric force N). Points from the MyoArm
#: bone meshes: UT from the C7 spinous process to the lateral third of the clavicle; MT from
#: the T1-T3 spinous processes to the medial scapular spine. F0 from PCSA x specific tension
#: (upper trapezius ~ 11 cm^2, middle ~ 10 cm^2 at 0.35 MPa; cf. the trapezius of Garner &
#: Pandy 2001, Comput Methods Biomech Biomed Eng 4:93).
PROXY_MUSCLES: dict[
    str, tuple[str, tuple[float, float, float], str, tuple[float, float, float], float]
] = {
    "TRAPupper": ("torso", (0.0, 0.135, 1.575), "clavicle_r", (-0.125, 0.095, 1.515), 400.0),
    "TRAPmid": ("torso", (0.0, 0.185, 1.465), "scapula_r", (-0.085, 0.19, 1.495), 350.0),
}
#: The girdle joints whose torque demand the scapulothoracic muscles meet (the real joints,
#: not MyoArm's "unrotated" phantoms).
GIRDLE_JOINTS = (
    "sternoclavicular_r2_r",
    "sternoclavicular_r3_r",
    "acromioclavicular_r1_r",
    "acromioclavicular_r2_r",
    "acromioclavicular_r3_r",
)
#: Share of the girdle's torque demand the two trapezius proxies are asked to meet: the rest
#: is carried by the scapulothoracic muscles MyoArm lacks and the harness does not press on
#: (serratus anterior, levator scapulae, rhomboids, lower trapezius); the upward-rotation
#: force couple is shared about equally by the trapezius and the serratus (Inman et al. 1944,
#: J Bone Joint Surg 26:1; Bagg & Forrest 1986, Am J Phys Med 65:111).
TRAPEZIUS_DEMAND_SHARE = 0.5


#: Poses sampled for the muscle length ranges: a fixed (unscrambled) Sobol sequence over the
#: arm joints' ranges, couplings applied; deterministic, no seed needed.
LENGTH_RANGE_SAMPLES = 1024
#: Muscles whose length the arm joints change less than this (m) keep myo-sim's range.
MIN_EXCURSION_M = 0.005


_LENGTH_RANGE_CACHE: dict[str, np.ndarray] = {}


def _geometry_key(m: mujoco.MjModel, n: int) -> str:
    """Digest of what a muscle's length depends on (bodies, sites, wraps, joints, couplings)."""
    h = hashlib.sha256(str(n).encode())
    for a in (
        m.body_pos,
        m.body_quat,
        m.site_pos,
        m.geom_size,
        m.geom_pos,
        m.geom_quat,
        m.jnt_range,
        m.jnt_pos,
        m.jnt_axis,
        m.eq_data,
        m.wrap_prm,
        m.actuator_lengthrange,
    ):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def reachable_length_range(body: MyoArmBody, n: int = LENGTH_RANGE_SAMPLES) -> np.ndarray:
    """Muscle-tendon length range (nu, 2) over the arm's in-range poses, with MuJoCo.

    MuJoCo defines an actuator's ``lengthrange`` as the range of its length over the joint
    ranges; the normalised fibre length maps it onto ``[range0, range1]``. myo-sim's compiled
    range for LAT1 (0.377-0.454 m) misses the length its path actually takes (0.25-0.35 m),
    which puts its fibre length below zero. This recomputes the range kinematically
    (``mj_kinematics`` + ``mj_tendon`` + ``mj_transmission``, the girdle coupled, the finger
    joints at qpos0 as everywhere in the twin) for every muscle whose length the arm joints
    change by more than ``MIN_EXCURSION_M``; the intrinsic hand muscles (constant length
    here) keep myo-sim's range.

    Args:
        body: the MyoArm.
        n: number of sampled poses (plus the reference pose).
    """
    from scipy.stats import qmc

    m, d = body.model, body.data
    key = _geometry_key(m, n)
    if key in _LENGTH_RANGE_CACHE:
        return _LENGTH_RANGE_CACHE[key].copy()
    lo, hi = body.arm_range_rad[:, 0], body.arm_range_rad[:, 1]
    u = qmc.Sobol(d=len(lo), scramble=False).random(n)
    q = np.vstack([m.qpos0[body.arm_qpos_adr], lo + u * (hi - lo)])
    qpos = body.full_qpos(q)
    length = np.empty((len(q), m.nu))
    for k in range(len(q)):
        d.qpos[:] = qpos[k]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_tendon(m, d)
        mujoco.mj_transmission(m, d)
        length[k] = d.actuator_length
    out = m.actuator_lengthrange.copy()
    lo_l, hi_l = length.min(axis=0), length.max(axis=0)
    moves = hi_l - lo_l > MIN_EXCURSION_M
    out[moves, 0] = lo_l[moves]
    out[moves, 1] = hi_l[moves]
    _LENGTH_RANGE_CACHE[key] = out.copy()
    return out


def _gain_length(L: np.ndarray, lmin: np.ndarray, lmax: np.ndarray) -> np.ndarray:
    """MuJoCo's active force-length curve (two quadratic splines each side of L = 1)."""
    a = 0.5 * (lmin + 1)
    b = 0.5 * (1 + lmax)
    eps = mujoco.mjMINVAL
    x1 = (L - lmin) / np.maximum(eps, a - lmin)
    x2 = (1 - L) / np.maximum(eps, 1 - a)
    x3 = (L - 1) / np.maximum(eps, b - 1)
    x4 = (lmax - L) / np.maximum(eps, lmax - b)
    fl = np.where(
        a >= L,
        0.5 * x1 * x1,
        np.where(L <= 1, 1 - 0.5 * x2 * x2, np.where(b >= L, 1 - 0.5 * x3 * x3, 0.5 * x4 * x4)),
    )
    return np.where((lmin > L) | (lmax < L), 0.0, fl)


def muscle_curves(
    length_m: np.ndarray,
    velocity_mps: np.ndarray,
    gainprm: np.ndarray,
    biasprm: np.ndarray,
    lengthrange: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised port of ``mju_muscleGain`` / ``mju_muscleBias`` (force > 0 means pulling).

    Args:
        length_m: actuator lengths (..., nu).
        velocity_mps: actuator velocities (..., nu).
        gainprm: ``model.actuator_gainprm`` (nu, >=9); biasprm likewise.
        lengthrange: ``model.actuator_lengthrange`` (nu, 2).

    Returns:
        gain (N per unit activation), passive force (N), normalised fibre length L.
    """
    eps = mujoco.mjMINVAL
    rng0, rng1, force, lmin, lmax = (gainprm[:, i] for i in (0, 1, 2, 4, 5))
    vmax, fvmax = gainprm[:, 6], gainprm[:, 8]
    l0 = (lengthrange[:, 1] - lengthrange[:, 0]) / np.maximum(eps, rng1 - rng0)
    L = rng0 + (length_m - lengthrange[:, 0]) / np.maximum(eps, l0)
    V = velocity_mps / np.maximum(eps, l0 * vmax)
    y = fvmax - 1
    fv = np.where(
        V <= -1,
        0.0,
        np.where(
            V <= 0, (V + 1) ** 2, np.where(y >= V, fvmax - (y - V) ** 2 / np.maximum(eps, y), fvmax)
        ),
    )
    gain = force * _gain_length(L, lmin, lmax) * fv
    # Passive curve with the bias parameters (MyoArm sets its own fpmax there).
    b_rng0, b_rng1, b_force, b_lmax, fpmax = (biasprm[:, i] for i in (0, 1, 2, 5, 7))
    b_l0 = (lengthrange[:, 1] - lengthrange[:, 0]) / np.maximum(eps, b_rng1 - b_rng0)
    Lb = b_rng0 + (length_m - lengthrange[:, 0]) / np.maximum(eps, b_l0)
    bb = 0.5 * (1 + b_lmax)
    xb = (Lb - 1) / np.maximum(eps, bb - 1)
    xc = (Lb - bb) / np.maximum(eps, bb - 1)
    passive = b_force * fpmax * np.where(Lb <= 1, 0.0, np.where(Lb <= bb, 0.5 * xb * xb, 0.5 + xc))
    return gain, passive, L


@dataclass
class MuscleState:
    """Activations and forces of MyoArm's muscles plus the trapezius proxies (T frames).

    Attributes:
        names: muscle names, MyoArm's actuators first, then the proxies.
        activation: activation in [0, 1], (T, n_muscles).
        force_n: tendon force (active + passive), N, (T, n_muscles).
        max_force_n: maximal isometric force F0 (n_muscles,).
        fibre_length_norm: fibre length over optimal length, (T, n_muscles).
        torque_residual_nm: |A a - b| per frame over the seven arm joints, (T,).
    """

    names: tuple[str, ...]
    activation: np.ndarray
    force_n: np.ndarray
    max_force_n: np.ndarray
    fibre_length_norm: np.ndarray
    torque_residual_nm: np.ndarray


def solve_activations(
    A: np.ndarray,
    b: np.ndarray,
    a0: np.ndarray,
    G: np.ndarray | None = None,
    h: np.ndarray | None = None,
    iterations: int = ACTIVE_SET_ITERATIONS,
) -> np.ndarray:
    """Batched bounded least-norm solve of ``min |a-a0|^2 + w|Aa-b|^2``, ``0<=a<=1``, ``Ga<=h``.

    An active-set iteration: solve, then clamp the muscles that left [0, 1] and turn the
    violated inequality rows into equalities, re-solve. A row's weight is set by its scale,
    as for the rows of A.

    Args:
        A: (T, n, nu) activation-to-torque maps.
        b: (T, n) torques to reach.
        a0: (T, nu) prior activations.
        G: (T, m, nu) inequality rows (none when omitted).
        h: (T, m) their bounds.
        iterations: active-set passes.
    """
    t, _, nu = A.shape
    if G is None or h is None:
        G, h = np.zeros((t, 0, nu)), np.zeros((t, 0))
    A = np.concatenate([A, G], axis=1)
    b = np.concatenate([b, h], axis=1)
    n_eq, n_all = A.shape[1] - G.shape[1], A.shape[1]
    eye = np.eye(n_all) / TORQUE_WEIGHT
    a = a0.copy()
    fixed_val = np.zeros((t, nu))
    free = np.ones((t, nu), dtype=bool)
    row_on = np.zeros((t, n_all), dtype=bool)
    row_on[:, :n_eq] = True
    todo = np.arange(t)  # frames whose active set is still changing
    for _ in range(iterations):
        Af = A[todo] * free[todo, None, :] * row_on[todo, :, None]
        base = np.where(free[todo], a0[todo], fixed_val[todo])
        r = (b[todo] - (A[todo] @ base[..., None])[..., 0]) * row_on[todo]
        y = np.linalg.solve(Af @ Af.transpose(0, 2, 1) + eye, r[..., None])
        a_t = base + (Af.transpose(0, 2, 1) @ y)[..., 0]
        a[todo] = a_t
        low, high = free[todo] & (a_t < 0.0), free[todo] & (a_t > 1.0)
        violated = ~row_on[todo] & ((A[todo] @ np.clip(a_t, 0, 1)[..., None])[..., 0] > b[todo])
        changed = (low | high).any(axis=1) | violated.any(axis=1)
        if not changed.any():
            break
        fixed_val[todo] = np.where(low, 0.0, np.where(high, 1.0, fixed_val[todo]))
        free[todo] &= ~(low | high)
        row_on[todo] |= violated
        todo = todo[changed]
    return np.clip(a, 0.0, 1.0)


def glenoid_normal_local(body: MyoArmBody) -> np.ndarray:
    """Unit normal of the glenoid fossa (from the fossa towards the humeral head), scapula frame.

    The direction from the centroid of the fossa's mesh vertices to the glenohumeral centre at
    MyoArm's reference pose: about 25 degrees anterior of lateral, the scapular plane's
    orientation (its ~30 degree anteversion on the thorax, e.g. Ludewig et al. 2009).
    """
    m, d = body.model, body.data
    d.qpos[:] = body.full_qpos(m.qpos0[body.arm_qpos_adr])
    mujoco.mj_kinematics(m, d)
    centre = d.xanchor[m.joint("shoulder_elv_r").id].copy()
    v = mesh_vertices(m, d, ("scapula_r",))
    rel = v - centre
    # MyoArm's world: x points to the left, so a right shoulder's medial side is +x.
    fossa = v[(np.linalg.norm(rel, axis=1) < GLENOID_RADIUS_M) & (rel[:, 0] > GLENOID_MEDIAL_M)]
    if len(fossa) < 10:
        raise RuntimeError(f"found {len(fossa)} glenoid vertices on the scapula mesh, need >= 10")
    n = centre - fossa.mean(axis=0)
    scap = m.body("scapula_r").id
    return d.xmat[scap].reshape(3, 3).T @ (n / np.linalg.norm(n))


class MuscleModel:
    """Muscle activations and forces of MyoArm (+ trapezius proxies) from a body state.

    Args:
        body: the standalone MyoArm that produced the body states.
        strength: every muscle's maximal force F0 over MyoArm's (and the proxies' own): a
            person whose muscles have a larger cross-section (PCSA) is stronger in
            proportion (:meth:`twin.body.profile.UserProfile.arm_area_ratio`); 1 is MyoArm.
    """

    def __init__(self, body: MyoArmBody, strength: float = 1.0) -> None:
        if not strength > 0:
            raise ValueError(f"muscle strength must be > 0 (a factor on F0), got {strength}")
        m = body.model
        self.body = body
        self.model = m
        self.strength = float(strength)
        # MuJoCo's muscle gain and passive curves scale with F0 (their third parameter).
        self.gainprm = m.actuator_gainprm.copy()
        self.biasprm = m.actuator_biasprm.copy()
        self.gainprm[:, 2] *= self.strength
        self.biasprm[:, 2] *= self.strength
        self.names = (*(m.actuator(i).name for i in range(m.nu)), *PROXY_MUSCLES)
        #: Length ranges the fibre lengths are normalised with (recomputed, see
        #: :func:`reachable_length_range`).
        self.length_range = reachable_length_range(body)
        self.n_myo = m.nu
        self.n_muscles = len(self.names)
        self.max_force_n = np.concatenate(
            [self.gainprm[:, 2], [self.strength * p[4] for p in PROXY_MUSCLES.values()]]
        )
        #: Columns of the coupling Jacobian of the seven arm joints (the balanced coordinates).
        self.arm_cols = np.array(
            [
                int(np.flatnonzero(body.independent_qpos == m.jnt_qposadr[m.joint(j).id])[0])
                for j in ARM_JOINTS
            ]
        )
        ref = body.state(body.rest_motion())
        R0 = ref.moment[0] @ ref.coupling_jac[0][:, self.arm_cols]
        # Muscles that cross a shoulder, elbow or forearm joint take part in co-contraction.
        self.cc_level = np.where(np.abs(R0[:, :5]).max(axis=1) > 2e-3, CO_CONTRACTION_LEVEL, 0.0)
        self.proxy_bodies = np.array(
            [[m.body(p[0]).id, m.body(p[2]).id] for p in PROXY_MUSCLES.values()]
        )
        # Proxy attachment points in their bodies' frames, from the qpos0 pose.
        x0, r0 = ref.xpos[0], ref.xmat[0]
        self.proxy_local = np.array(
            [
                [r0[bo].T @ (np.array(po) - x0[bo]), r0[bi].T @ (np.array(pi) - x0[bi])]
                for (bo, bi), (_, po, _, pi, *_rest) in zip(
                    self.proxy_bodies, PROXY_MUSCLES.values(), strict=True
                )
            ]
        )
        self.proxy_rest_length = self.proxy_lengths(ref)[0]
        # Glenohumeral stability: the fossa's axes in the scapula's frame and the arm's weight.
        self.scapula_body = m.body("scapula_r").id
        n = glenoid_normal_local(body)
        # Fossa axes at the reference pose: anterior-posterior horizontal, the other along it.
        up = ref.xmat[0, self.scapula_body].T @ np.array([0.0, 0.0, 1.0])
        e_ap = np.cross(n, up)
        e_ap /= np.linalg.norm(e_ap)
        self.glenoid_axes_local = np.stack([n, e_ap, np.cross(n, e_ap)], axis=1)
        #: The weight of everything distal of the glenohumeral joint (N, world frame).
        self.arm_weight_n = m.body_mass[body.arm_side_body].sum() * m.opt.gravity
        #: Girdle joints (ids, dof addresses) and, per proxy, which of them move its insertion.
        self.girdle_jnt = np.array([m.joint(j).id for j in GIRDLE_JOINTS])
        self.girdle_dof = m.jnt_dofadr[self.girdle_jnt]
        self.proxy_moves = np.zeros((len(PROXY_MUSCLES), len(GIRDLE_JOINTS)))
        for k, (_, ins) in enumerate(self.proxy_bodies):
            chain = set()
            b = int(ins)
            while b > 0:
                chain.add(b)
                b = int(m.body_parentid[b])
            self.proxy_moves[k] = [m.jnt_bodyid[j] in chain for j in self.girdle_jnt]

    def glenoid_frame(self, state: BodyState) -> tuple[np.ndarray, np.ndarray]:
        """Glenoid normal (T, 3) and its anterior-posterior and superior-inferior axes (T, 3, 2)."""
        frame = state.xmat[:, self.scapula_body] @ self.glenoid_axes_local
        return frame[:, :, 0], frame[:, :, 1:]

    def stability_rows(
        self, state: BodyState, gain: np.ndarray, passive: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Glenohumeral stability as inequality rows ``G a <= h`` (T, 4, nu), (T, 4).

        The load on the glenoid ``J = U^T (gain a + passive) + M g`` (quasi-static: the arm's
        weight, not its inertia) must lie in a pyramid around the fossa's inward normal:
        ``|e_k . J| <= mu_k (-n . J)`` along its anterior-posterior and superior-inferior axes.
        """
        n, tangents = self.glenoid_frame(state)
        rows = []
        for k, mu in enumerate(GLENOID_STABILITY_RATIO):
            for sign in (1.0, -1.0):
                rows.append(sign * tangents[:, :, k] + mu * n)
        c = np.stack(rows, axis=1)  # (T, 4, 3): c . J <= 0
        c_u = np.einsum("tki,tji->tkj", c, state.humerus_pull)
        G = c_u * gain[:, None, :]
        h = -(np.einsum("tkj,tj->tk", c_u, passive) + c @ self.arm_weight_n)
        return G, h

    def glenoid_load(self, state: BodyState, force_n: np.ndarray) -> np.ndarray:
        """Load the arm puts on the glenoid (N), (T, 3): ``sum_j F_j u_j + M g``."""
        return np.einsum("tj,tji->ti", force_n[:, : self.n_myo], state.humerus_pull) + (
            self.arm_weight_n
        )

    def proxy_points(self, state: BodyState) -> np.ndarray:
        """World points (T, n_proxy, 2, 3) of the proxies' origins and insertions."""
        out = []
        for k in range(len(PROXY_MUSCLES)):
            pts = []
            for e in range(2):
                b = self.proxy_bodies[k, e]
                pts.append(state.xpos[:, b] + state.xmat[:, b] @ self.proxy_local[k, e])
            out.append(np.stack(pts, axis=1))
        return np.stack(out, axis=1)

    def proxy_moment_arms(self, state: BodyState) -> np.ndarray:
        """d length / d q of each proxy on the girdle joints (T, n_proxy, n_girdle), m/rad.

        For a hinge with world axis e at anchor c moving the insertion p: ``u . (e x (p - c))``
        with u the unit vector from origin to insertion (the origin is on the torso).
        """
        p = self.proxy_points(state)
        u = p[:, :, 1] - p[:, :, 0]
        u /= np.linalg.norm(u, axis=-1, keepdims=True)
        e = state.xaxis[:, self.girdle_jnt]  # (T, G, 3)
        c = state.xanchor[:, self.girdle_jnt]
        lever = p[:, :, None, 1] - c[:, None]  # (T, K, G, 3)
        dl = np.einsum("tki,tkgi->tkg", u, np.cross(e[:, None], lever))
        return dl * self.proxy_moves[None]

    def girdle_demand_nm(self, state: BodyState, force_n: np.ndarray) -> np.ndarray:
        """Generalised force the girdle joints still need after MyoArm's muscles (T, n_girdle).

        The coupled girdle is held on its rhythm by MyoArm's joint equalities; in the body
        that is the scapulothoracic muscles' work. With MuJoCo's sign (a tendon's force F
        adds ``-moment^T F`` to the generalised forces) the demand is
        ``qfrc_required[g] + (moment^T F)[g]``.
        """
        g = self.girdle_dof
        return state.qfrc_required[:, g] + np.einsum("tjg,tj->tg", state.moment[:, :, g], force_n)

    def proxy_lengths(self, state: BodyState) -> np.ndarray:
        """Straight-line lengths (T, n_proxy) of the proxy muscles (m)."""
        p = self.proxy_points(state)
        return np.linalg.norm(p[:, :, 1] - p[:, :, 0], axis=-1)

    def __call__(self, state: BodyState) -> MuscleState:
        """Activations and forces for every frame of ``state``."""
        gain, passive, L = muscle_curves(
            state.actuator_length,
            state.actuator_velocity,
            self.gainprm,
            self.biasprm,
            self.length_range,
        )
        # R_ind[t] = C^T R^T : moments of each muscle's tension on the independent coordinates.
        C_T = state.coupling_jac[:, :, self.arm_cols].transpose(0, 2, 1)
        R_ind = C_T @ state.moment.transpose(0, 2, 1)
        b = (C_T @ state.qfrc_required[..., None])[..., 0] + (R_ind @ passive[..., None])[..., 0]
        A = -R_ind * gain[:, None, :]
        G, h = self.stability_rows(state, gain, passive)
        scale = np.sqrt(GH_STABILITY_WEIGHT / TORQUE_WEIGHT)
        a0 = TONE + state.co_contraction[:, None] * self.cc_level[None, :]
        a = solve_activations(A, b, a0, scale * G, scale * h)
        residual = np.linalg.norm((A @ a[..., None])[..., 0] - b, axis=1)
        force = a * gain + passive

        # Trapezius proxies: their share of the girdle's own torque demand, met with the
        # same bounded least-effort solve (their moments on the girdle joints from geometry).
        f0 = self.max_force_n[self.n_myo :]
        demand = self.girdle_demand_nm(state, force)
        A_p = -self.proxy_moment_arms(state).transpose(0, 2, 1) * f0[None, None, :]
        a0_p = np.broadcast_to(
            (TONE + state.co_contraction * CO_CONTRACTION_LEVEL)[:, None], (len(force), len(f0))
        )
        a_proxy = solve_activations(A_p, TRAPEZIUS_DEMAND_SHARE * demand, np.array(a0_p))
        l_proxy = self.proxy_lengths(state) / self.proxy_rest_length
        return MuscleState(
            names=self.names,
            activation=np.concatenate([a, a_proxy], axis=1),
            force_n=np.concatenate([force, a_proxy * f0], axis=1),
            max_force_n=self.max_force_n,
            fibre_length_norm=np.concatenate([L, l_proxy], axis=1),
            torque_residual_nm=residual,
        )
