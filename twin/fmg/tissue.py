"""Tissue mechanics: from muscle states and body motion to the force on each push button.

For button i (a spherical dome pressed against the skin by its strap) and muscle j:

- weight ``w_ij = exp(-d_ij^2 / (2 SIGMA^2))``, ``d_ij`` the distance from the button to the
  muscle's path (polyline of MyoArm's path sites, or the proxy's line), every frame: as the
  scapula slides under the harness, other muscles come under a button;
- thickness ``h_j = h0_j (L_ref / L)^NU (1 + ALPHA g(a_j))``: constant-volume thickening
  with fibre shortening plus contraction thickening, ``g(a) = (1 - e^{-a/A_SAT}) /
  (1 - e^{-1/A_SAT})``; bulge ``b_j = h_j - h_j,rest``;
- skin displacement along the inward normal from the bones near the button (scapula,
  clavicle, humerus) moving relative to the harness on the torso: ``delta_i = -sum_b
  beta_ib (s_ib(t) - s_i,ref) . n_i`` with ``beta_ib`` the share of the skin bone b drags;
- the band's sites turned back about the humerus's long axis: the skin under the band
  follows only part of the bone's axial rotation;
- hardness: tissue stiffness ``k_i = K_TISSUE (1 + KAPPA sum_j w^_ij a_j)`` (elastography shows
  muscle stiffness rising with activation) and intramuscular pressure ``p_j = P_MVC F_j/F0_j``
  of which a fraction ``ETA`` reaches the skin over the button area;

    F_i = max(0, P_i(t) + k_s,i (sum_j w_ij b_j + delta_i) + H_i) + ETA A_BUTTON sum_j w_ij p_j

with ``P_i(t)`` the strap preload (donning, relaxing with skin warm-up), ``k_s,i`` the
tissue stiffness ``k_i`` in series with the holder (harness panel, strap or band) and
``H_i`` what the band's or strap's own stretch adds (:mod:`twin.fmg.tension`: a biceps
bulging in front tightens the band on the triceps buttons). Sources and values:
docs/fmg-model.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from twin.fmg.body import BodyState, MyoArmBody
from twin.fmg.donning import Donning
from twin.fmg.layout import FsrLayout, mesh_geoms, mesh_vertices
from twin.fmg.muscles import MuscleModel, MuscleState
from twin.fmg.tension import HolderTension

SIGMA_M = 0.025  # lateral reach of a muscle's pressure field at the skin
CANDIDATE_RADIUS_M = 0.075  # 3 SIGMA  # pairs farther than this at the reference pose are ignored
NU = 0.5  # thickness ~ L^-1/2 at constant volume with isotropic cross-section
ALPHA = 0.2  # thickness increase at maximal contraction (ultrasound: 10-30 %)
A_SAT = 0.3  # thickening saturates above ~30 % MVC (Hodges et al. 2003)
SPECIFIC_TENSION_PA = 0.35e6  # PCSA = F0 / sigma
THICKNESS_PER_SQRT_PCSA = 0.3  # flat muscle, width ~ 11 x thickness
THICKNESS_RANGE_M = (0.005, 0.035)
#: Fibre lengths (over optimal) where the constant-volume thickening is evaluated: muscles
#: operate within about 0.5-1.6 L0 in vivo (Burkholder & Lieber 2001, J Exp Biol 204:1529);
#: the few model poses beyond (joint-range corners) take the band's edge.
FIBRE_LENGTH_BAND = (0.5, 1.6)
P_MVC_PA = 30e3  # intramuscular pressure at maximal force (~225 mmHg)
ETA = 0.3  # share of intramuscular pressure reaching the skin under a button
A_BUTTON_M2 = np.pi * (0.00953 / 2) ** 2  # A301 sensing area, 9.53 mm diameter
#: Contact stiffness of a button on relaxed tissue (N/m): flat punch on a half-space,
#: k = 2 E a / (1 - nu^2) with E ~ 20 kPa (relaxed soft tissue), a = 6 mm, nu = 0.5.
K_TISSUE_N_PER_M = 320.0
KAPPA = 3.0  # tissue stiffness rise at full activation of the muscles under a button
#: Stiffness of what holds the button (N/m): the elastic back panel lifts as a whole, the
#: narrow strap less so, the band's circumference resists a bulge most. In series with the
#: tissue: an outward skin displacement d changes the force by k_t k_h / (k_t + k_h) d.
K_HOLDER_N_PER_M = {"harness_back": 100.0, "shoulder_strap": 150.0, "arm_band": 250.0}
#: Skin follows a bone fully within BETA_NEAR_M of its surface, not at all beyond BETA_FAR_M.
BETA_NEAR_M, BETA_FAR_M = 0.03, 0.06
#: Bones whose motion drags the skin under the torso's buttons: the scapula and clavicle under
#: the harness and strap, and the humerus, whose head moves the posterior shoulder's skin.
SKIN_FOLLOW_BODIES = ("scapula_r", "clavicle_r", "humerus_r")
#: Share of the humerus's axial rotation that the upper-arm skin, and the band riding on it,
#: follow: skin-mounted sensors on the upper arm capture about 50-80 % of humeral axial
#: rotation (Cutti et al. 2005, Gait Posture 21:341; Hamming et al. 2012, J Biomech 45:1784).
BAND_AXIAL_FOLLOW = 0.65
#: The joint whose rotation the band lags, about its own axis (the humerus's long axis).
HUMERAL_ROTATION_JOINT = "shoulder_rot_r"
#: Bones that block pressure between a muscle and a button (thorax with ribs and spine,
#: the girdle, the humerus): a muscle behind a bony plate (subscapularis on the rib side of
#: the scapula, a tendon inside the humeral groove) does not press the skin.
OCCLUDING_BODIES = ("torso", "scapula_r", "clavicle_r", "humerus_r")
#: A line of sight is cut this far (m) short of the muscle path: path sites sit on the bone
#: their muscle attaches to, which must not occlude its own muscle.
OCCLUSION_END_MARGIN_M = 0.004
#: Path segments (counted from the origin) that are tendon, not belly: they do not bulge or
#: press. The biceps long head runs as a tendon from the supraglenoid tubercle over the
#: humeral head and down the intertubercular groove (about 9 cm; Gray's Anatomy, 41st ed.).
TENDON_SEGMENTS = {"BIClong": 3}
#: Muscles whose names differ only by a trailing compartment number are one muscle
#: (DELT1-3, PECM1-3, LAT1-3): one sheet under a button, not separate layers that add up.


@dataclass
class MusclePaths:
    """Path points of every muscle, in their bodies' frames.

    Attributes:
        body: body id of each point, (P,).
        local: point in its body's frame (m), (P, 3).
        muscle: muscle index of each point, (P,).
        seg_a, seg_b: point indices of each path segment, (S,); seg_muscle: its muscle.
    """

    body: np.ndarray
    local: np.ndarray
    muscle: np.ndarray
    seg_a: np.ndarray
    seg_b: np.ndarray
    seg_muscle: np.ndarray

    def world(self, state: BodyState) -> np.ndarray:
        """Points in the world (T, P, 3)."""
        return state.xpos[:, self.body] + np.einsum(
            "tpij,pj->tpi", state.xmat[:, self.body], self.local
        )


def muscle_paths(muscles: MuscleModel) -> MusclePaths:
    """Path points of MyoArm's muscles (the site points of their tendons) and the proxies."""
    m = muscles.model
    body: list[int] = []
    local: list[np.ndarray] = []
    muscle: list[int] = []
    seg_a: list[int] = []
    seg_b: list[int] = []
    seg_m: list[int] = []
    for j in range(m.nu):
        t = m.actuator_trnid[j, 0]
        first = len(body)
        for k in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]):
            if m.wrap_type[k] == mujoco.mjtWrap.mjWRAP_SITE:
                s = m.wrap_objid[k]
                body.append(m.site_bodyid[s])
                local.append(m.site_pos[s])
                muscle.append(j)
        skip = TENDON_SEGMENTS.get(muscles.names[j], 0)
        for p in range(first + skip, len(body) - 1):
            seg_a.append(p)
            seg_b.append(p + 1)
            seg_m.append(j)
    for k in range(len(muscles.proxy_bodies)):
        j = muscles.n_myo + k
        for e in range(2):
            body.append(muscles.proxy_bodies[k, e])
            local.append(muscles.proxy_local[k, e])
            muscle.append(j)
        seg_a.append(len(body) - 2)
        seg_b.append(len(body) - 1)
        seg_m.append(j)
    return MusclePaths(
        body=np.array(body),
        local=np.array(local),
        muscle=np.array(muscle),
        seg_a=np.array(seg_a),
        seg_b=np.array(seg_b),
        seg_muscle=np.array(seg_m),
    )


def point_segment_distance_xyz(
    p: list[np.ndarray], a: list[np.ndarray], b: list[np.ndarray]
) -> np.ndarray:
    """Distance from points p to segments a-b, each given as [x, y, z] arrays (broadcast)."""
    ux, uy, uz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    wx, wy, wz = p[0] - a[0], p[1] - a[1], p[2] - a[2]
    t = (wx * ux + wy * uy + wz * uz) / np.maximum(ux * ux + uy * uy + uz * uz, 1e-12)
    np.clip(t, 0.0, 1.0, out=t)
    dx, dy, dz = wx - t * ux, wy - t * uy, wz - t * uz
    return np.sqrt(dx * dx + dy * dy + dz * dz)


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points p to segments a-b, all (..., 3), broadcast."""
    return point_segment_distance_xyz(
        [p[..., i] for i in range(3)], [a[..., i] for i in range(3)], [b[..., i] for i in range(3)]
    )


def _world_xyz(state: BodyState, bodies: np.ndarray, local: np.ndarray) -> list[np.ndarray]:
    """World x, y, z (each (T, P)) of points fixed in ``bodies`` at ``local`` (P, 3)."""
    pos, rot = state.xpos[:, bodies], state.xmat[:, bodies]
    return [
        pos[..., c]
        + rot[..., c, 0] * local[:, 0]
        + rot[..., c, 1] * local[:, 1]
        + rot[..., c, 2] * local[:, 2]
        for c in range(3)
    ]


def axis_rotation(axis: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """Rotation matrices (T, 3, 3) by ``angle_rad`` (T,) about the unit ``axis`` (Rodrigues)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s, c = np.sin(angle_rad)[:, None, None], np.cos(angle_rad)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def compartment_base(name: str) -> str:
    """A muscle's name without its compartment number (``LAT2`` -> ``LAT``)."""
    return name.rstrip("0123456789") or name


def bone_triangles(model: mujoco.MjModel, data: mujoco.MjData, bodies: tuple[str, ...]):
    """World triangles (F, 3, 3) of the mesh geoms of ``bodies`` at the current pose."""
    return np.concatenate([v[f] for v, f in mesh_geoms(model, data, bodies)])


def segments_cross_bone(a: np.ndarray, b: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Whether each segment a-b (S, 3) crosses any triangle (Moeller-Trumbore), (S,) bool."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    tri = np.ascontiguousarray(tri, dtype=np.float64)
    return _segments_cross_bone(a, b, tri, tri.min(axis=1), tri.max(axis=1))


@numba.njit(cache=True)
def _segments_cross_bone(
    a: np.ndarray, b: np.ndarray, tri: np.ndarray, tri_lo: np.ndarray, tri_hi: np.ndarray
) -> np.ndarray:  # pragma: no cover - compiled; checked against the vectorised test in tests
    """:func:`segments_cross_bone`, one segment at a time: only the triangles whose box
    meets the segment's (grown by 1 mm) are tested (a donning's 388 segments against
    MyoArm's 28,840 bone triangles took 0.6 s vectorised)."""
    hit = np.zeros(a.shape[0], dtype=np.bool_)
    for s in range(a.shape[0]):
        ox, oy, oz = a[s, 0], a[s, 1], a[s, 2]
        dx, dy, dz = b[s, 0] - ox, b[s, 1] - oy, b[s, 2] - oz
        lo0, hi0 = min(ox, b[s, 0]) - 1e-3, max(ox, b[s, 0]) + 1e-3
        lo1, hi1 = min(oy, b[s, 1]) - 1e-3, max(oy, b[s, 1]) + 1e-3
        lo2, hi2 = min(oz, b[s, 2]) - 1e-3, max(oz, b[s, 2]) + 1e-3
        for f in range(tri.shape[0]):
            if (
                tri_hi[f, 0] < lo0
                or tri_lo[f, 0] > hi0
                or tri_hi[f, 1] < lo1
                or tri_lo[f, 1] > hi1
                or tri_hi[f, 2] < lo2
                or tri_lo[f, 2] > hi2
            ):
                continue
            v0x, v0y, v0z = tri[f, 0, 0], tri[f, 0, 1], tri[f, 0, 2]
            e1x, e1y, e1z = tri[f, 1, 0] - v0x, tri[f, 1, 1] - v0y, tri[f, 1, 2] - v0z
            e2x, e2y, e2z = tri[f, 2, 0] - v0x, tri[f, 2, 1] - v0y, tri[f, 2, 2] - v0z
            px, py, pz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x
            det = e1x * px + e1y * py + e1z * pz
            if not abs(det) > 1e-12:
                continue
            inv = 1.0 / det
            tx, ty, tz = ox - v0x, oy - v0y, oz - v0z
            u = (tx * px + ty * py + tz * pz) * inv
            qx, qy, qz = ty * e1z - tz * e1y, tz * e1x - tx * e1z, tx * e1y - ty * e1x
            v = (dx * qx + dy * qy + dz * qz) * inv
            t = (e2x * qx + e2y * qy + e2z * qz) * inv
            if u >= 0 and v >= 0 and u + v <= 1 and t > 0 and t < 1:
                hit[s] = True
                break
    return hit


def muscle_thickness_m(max_force_n: np.ndarray) -> np.ndarray:
    """Resting thickness of each muscle from its PCSA (F0 / specific tension)."""
    pcsa = max_force_n / SPECIFIC_TENSION_PA
    return np.clip(THICKNESS_PER_SQRT_PCSA * np.sqrt(pcsa), *THICKNESS_RANGE_M)


def thickness_m(
    h0: np.ndarray, fibre_length_norm: np.ndarray, l_ref: np.ndarray, activation: np.ndarray
) -> np.ndarray:
    """Muscle thickness (m) with fibre shortening and contraction, (T, n_muscles)."""
    g = (1.0 - np.exp(-activation / A_SAT)) / (1.0 - np.exp(-1.0 / A_SAT))
    lo, hi = FIBRE_LENGTH_BAND
    ratio = np.clip(l_ref, lo, hi) / np.clip(fibre_length_norm, lo, hi)
    return h0 * ratio**NU * (1.0 + ALPHA * g)


class TissueModel:
    """Button forces for one donning, from body and muscle states.

    Args:
        body: the standalone MyoArm.
        muscles: its muscle model.
        layout: the nominal sites (sections, carriers).
        donning: this session's fit (donned positions, normals, preloads).
    """

    def __init__(
        self, body: MyoArmBody, muscles: MuscleModel, layout: FsrLayout, donning: Donning
    ) -> None:
        m = body.model
        self.layout = layout
        self.donning = donning
        self.carrier = np.array([m.body(c).id for c in layout.carrier])
        self.pos_local = donning.pos_local
        self.normal_local = donning.normal_local
        self.k_holder = np.array([K_HOLDER_N_PER_M[s] for s in layout.section])
        # The band turns less than the humerus under it: its sites are turned back about the
        # humerus's long axis by (1 - BAND_AXIAL_FOLLOW) of the rotation from the reference.
        rot_j = m.joint(HUMERAL_ROTATION_JOINT).id
        self.band = np.flatnonzero(self.carrier == m.jnt_bodyid[rot_j])
        self.rot_qpos = int(m.jnt_qposadr[rot_j])
        self.rot_ref = float(m.qpos0[self.rot_qpos])
        self.rot_axis_local = m.jnt_axis[rot_j].copy()
        self.rot_anchor_local = m.jnt_pos[rot_j].copy()
        self.h0 = muscle_thickness_m(muscles.max_force_n)
        self.paths = muscle_paths(muscles)

        rest = body.state(body.rest_motion())
        rest_m = muscles(rest)
        self.l_ref = rest_m.fibre_length_norm[0]
        self.h_rest = thickness_m(
            self.h0, rest_m.fibre_length_norm[:1], self.l_ref, rest_m.activation[:1]
        )[0]
        b_ref, n_ref = (x[0] for x in self._buttons(rest))  # (N, 3) each
        pts = self.paths.world(rest)[0]
        self.tension = HolderTension(
            b_ref,
            n_ref,
            layout.section,
            pts[self.paths.seg_a],
            pts[self.paths.seg_b],
            self.paths.seg_muscle,
            muscles.max_force_n,
            rest.xpos[0, m.body("humerus_r").id],
            rest.xpos[0, m.body("ulna_r").id],
        )

        # Skin followers: every bone near a torso-carried button drags the skin under it by a
        # share that falls with the bone's distance (shares summing above 1 are normalised).
        n = len(b_ref)
        data = body.data
        data.qpos[:] = rest.qpos[0]
        mujoco.mj_kinematics(m, data)
        on_torso = np.array([c == "torso" for c in layout.carrier])
        self.follow_body = np.array([m.body(name).id for name in SKIN_FOLLOW_BODIES])
        beta = np.zeros((n, len(SKIN_FOLLOW_BODIES)))
        for k, name in enumerate(SKIN_FOLLOW_BODIES):
            v = mesh_vertices(m, data, (name,))
            dist = np.linalg.norm(b_ref[:, None, :] - v[None], axis=-1).min(axis=1)
            beta[:, k] = np.clip((BETA_FAR_M - dist) / (BETA_FAR_M - BETA_NEAR_M), 0.0, 1.0)
        beta *= on_torso[:, None]
        self.beta = beta / np.maximum(beta.sum(axis=1, keepdims=True), 1.0)  # (N, B)
        x0, r0 = rest.xpos[0], rest.xmat[0]
        f = self.follow_body
        # Each button's skin point in each follower's frame, (N, B, 3).
        self.follow_local = np.einsum("bji,nbj->nbi", r0[f], b_ref[:, None, :] - x0[f][None])
        self.skin_ref = b_ref.copy()

        # Candidate (button, segment) pairs, grouped by (button, muscle).
        d = point_segment_distance(
            b_ref[:, None, :], pts[self.paths.seg_a][None], pts[self.paths.seg_b][None]
        )  # (N, S)
        pair_i, pair_s = np.nonzero(d < CANDIDATE_RADIUS_M)
        # Bone occlusion: the line from the button to the nearest point of the segment
        # (stopped short of the path, whose sites lie on their own bone) must not cross bone.
        a, b = pts[self.paths.seg_a[pair_s]], pts[self.paths.seg_b[pair_s]]
        ab = b - a
        u = np.clip(
            ((b_ref[pair_i] - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0.0, 1.0
        )
        near = a + u[:, None] * ab
        sight = near - b_ref[pair_i]
        dist = np.linalg.norm(sight, axis=1, keepdims=True)
        end = b_ref[pair_i] + sight * np.clip(
            1.0 - OCCLUSION_END_MARGIN_M / np.maximum(dist, 1e-9), 0.0, 1.0
        )
        blocked = segments_cross_bone(b_ref[pair_i], end, bone_triangles(m, data, OCCLUDING_BODIES))
        pair_i, pair_s = pair_i[~blocked], pair_s[~blocked]
        seg_muscle = self.paths.seg_muscle[pair_s]
        key = pair_i * (muscles.n_muscles + 1) + seg_muscle
        order = np.lexsort((pair_s, key))
        self.pair_i, pair_s, key = pair_i[order], pair_s[order], key[order]
        # Only the path points of candidate segments are evaluated per frame.
        used, inv = np.unique(
            np.concatenate([self.paths.seg_a[pair_s], self.paths.seg_b[pair_s]]),
            return_inverse=True,
        )
        self.point_body, self.point_local = self.paths.body[used], self.paths.local[used]
        self.pair_a, self.pair_b = inv[: len(pair_s)], inv[len(pair_s) :]
        group_start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        self.group_sensor = self.pair_i[group_start]
        self.group_muscle = self.paths.seg_muscle[pair_s[group_start]]
        # Pairs of each group as columns of a padded table (pad -> an always-zero column).
        sizes = np.diff(np.r_[group_start, len(key)])
        self.group_pairs = np.full((sizes.max(), len(group_start)), len(key))
        for g, (s0, size) in enumerate(zip(group_start, sizes, strict=True)):
            self.group_pairs[:size, g] = np.arange(s0, s0 + size)
        # Compartments of one muscle under one button: (button, muscle) groups -> one unit,
        # as columns of a padded table (pad -> a zero column appended to the weights).
        base = {nm: compartment_base(nm) for nm in muscles.names}
        unit_key: dict[tuple[int, str], int] = {}
        members: list[list[int]] = []
        for g, (i, j) in enumerate(zip(self.group_sensor, self.group_muscle, strict=True)):
            k = unit_key.setdefault((int(i), base[muscles.names[j]]), len(members))
            if k == len(members):
                members.append([])
            members[k].append(g)
        n_g = len(group_start)
        self.unit_groups = np.full((max(len(mm) for mm in members), len(members)), n_g)
        for k, mm in enumerate(members):
            self.unit_groups[: len(mm), k] = mm
        self.unit_sensor = np.array([self.group_sensor[mm[0]] for mm in members])
        self.unit_member = np.zeros((n_g, len(members)))
        for k, mm in enumerate(members):
            self.unit_member[mm, k] = 1.0
        self.scatter = np.zeros((len(members), n))
        self.scatter[np.arange(len(members)), self.unit_sensor] = 1.0

    def _buttons(self, state: BodyState) -> tuple[np.ndarray, np.ndarray]:
        """Button centres and inward normals in the world, (T, N, 3) each."""
        rot = state.xmat[:, self.carrier]
        pos_local = np.broadcast_to(self.pos_local, (len(state), *self.pos_local.shape)).copy()
        nrm_local = np.broadcast_to(self.normal_local, pos_local.shape).copy()
        if len(self.band):
            lag = -(1.0 - BAND_AXIAL_FOLLOW) * (state.qpos[:, self.rot_qpos] - self.rot_ref)
            turn = axis_rotation(self.rot_axis_local, lag)  # (T, 3, 3)
            c = self.rot_anchor_local
            pos_local[:, self.band] = (
                np.einsum("tij,nj->tni", turn, self.pos_local[self.band] - c) + c
            )
            nrm_local[:, self.band] = np.einsum("tij,nj->tni", turn, self.normal_local[self.band])
        pos = state.xpos[:, self.carrier] + (rot @ pos_local[..., None])[..., 0]
        nrm = (rot @ nrm_local[..., None])[..., 0]
        return pos, nrm

    def weights(self, state: BodyState, button_pos: np.ndarray | None = None) -> np.ndarray:
        """Button-muscle weights (T, G) for the candidate groups (max over a path's segments).

        Args:
            state: the body state.
            button_pos: the button centres of :meth:`_buttons`, when already computed.
        """
        # Coordinate-major (x, y, z arrays of shape (T, ...)) in float32: the gathers and the
        # arithmetic then run on contiguous, cache-sized blocks (4x faster than float64 (..., 3));
        # float32 resolves distances to well below a micrometre.
        pos = self._buttons(state)[0] if button_pos is None else button_pos
        btn = [np.ascontiguousarray(pos[..., c], dtype=np.float32) for c in range(3)]
        pts = [c.astype(np.float32) for c in _world_xyz(state, self.point_body, self.point_local)]
        d = point_segment_distance_xyz(
            [c[:, self.pair_i] for c in btn],
            [c[:, self.pair_a] for c in pts],
            [c[:, self.pair_b] for c in pts],
        )
        w = np.zeros((len(d), d.shape[1] + 1), dtype=np.float32)
        w[:, :-1] = np.exp(np.float32(-0.5 / SIGMA_M**2) * d * d)
        out = w[:, self.group_pairs[0]]
        for row in self.group_pairs[1:]:
            np.maximum(out, w[:, row], out=out)
        return out.astype(np.float64)

    def skin_compression_m(
        self, state: BodyState, button_normal: np.ndarray | None = None
    ) -> np.ndarray:
        """Skin pushed into each button by the bones under it, along the inward normal (T, N).

        Args:
            state: the body state.
            button_normal: the inward normals of :meth:`_buttons`, when already computed.
        """
        nrm = self._buttons(state)[1] if button_normal is None else button_normal
        f = self.follow_body
        # Where each follower carries the button's skin point, (T, N, B, 3).
        skin = state.xpos[:, None, f] + np.einsum(
            "tbij,nbj->tnbi", state.xmat[:, f], self.follow_local
        )
        moved = np.einsum("nb,tnbi->tni", self.beta, skin - self.skin_ref[None, :, None])
        return -(moved * nrm).sum(axis=2)

    def unit_weights(self, w: np.ndarray) -> np.ndarray:
        """Weight (T, U) of each (button, muscle) unit: the max over its compartments."""
        wp = np.concatenate([w, np.zeros((len(w), 1))], axis=1)
        out = wp[:, self.unit_groups[0]]
        for row in self.unit_groups[1:]:
            np.maximum(out, wp[:, row], out=out)
        return out

    def forces_n(self, state: BodyState, muscles: MuscleState) -> np.ndarray:
        """Force on every button (N), (T, N_FSR)."""
        pos, nrm = self._buttons(state)  # once: the band's turn is per frame
        w = self.weights(state, pos)
        j = self.group_muscle
        unit_w = self.unit_weights(w)
        w_sum = np.maximum(w @ self.unit_member, 1e-12)

        def under_button(x: np.ndarray) -> np.ndarray:
            """Per button: sum over units of unit weight x the compartments' weighted mean."""
            return (unit_w * ((w * x) @ self.unit_member) / w_sum) @ self.scatter

        h = thickness_m(self.h0, muscles.fibre_length_norm, self.l_ref, muscles.activation)
        muscle_bulge = h - self.h_rest
        bulge = under_button(muscle_bulge[:, j])
        # Weighted mean activation under the button; far-away muscles count only by weight.
        act = under_button(muscles.activation[:, j]) / np.maximum(unit_w @ self.scatter, 1.0)
        k_t = K_TISSUE_N_PER_M * (1.0 + KAPPA * act)
        k_s = k_t * self.k_holder / (k_t + self.k_holder)
        pressure = under_button((P_MVC_PA * muscles.force_n / muscles.max_force_n)[:, j])
        preload = self.donning.preload_at(state.t_s)
        skin = self.skin_compression_m(state, nrm)
        # A button seated deeper presses the skin in by its seat depth (donning).
        indent = bulge + skin + self.donning.seat_depth_m
        held = self.tension.forces_n(muscle_bulge, bulge, skin)
        spring = np.maximum(preload + k_s * indent + held, 0.0)
        return spring + ETA * A_BUTTON_M2 * pressure
