"""Holder tension: the band and the shoulder strap press every button they carry harder when
they are stretched.

A belt of tension ``T`` over a surface of radius ``r`` presses it with ``T / r`` per unit
length (the capstan / Laplace relation); a push button standing proud of the skin takes the
load of the ``BUTTON_CONTACT_M`` of belt it lifts, ``T s / r``. The donning preload is the
tension the wearer fastened; this module adds what the motion adds, ``K dL s / r``, with
``dL`` how much longer the holder's path over the body has become and ``K`` its stiffness:

- the **arm band** is a closed loop: its circumference grows by ``dC = 2 pi sum_j c_j b_j``,
  with ``b_j`` the thickness change of each muscle in the arm's cross-section at the band
  (deltoid, triceps, biceps, coracobrachialis in MyoArm) and ``c_j`` its share of the ring
  (by cross-sectional area, F0 / specific tension). A biceps that bulges in front tightens
  the band on the triceps buttons behind: the 4 band buttons read the whole arm, not only
  what lies under them;
- each **strap column** is a strip over the shoulder's top: an outward displacement
  ``delta_k`` of the surface under button k (muscle bulge plus skin moved by the girdle)
  over the wrap angle ``phi_k`` that button stands for lengthens it by ``sum_k phi_k
  delta_k``; its tension presses all of the column's buttons.

The geometry (wrap angles, radii, the band's plane) is taken once from the donned buttons at
MyoArm's reference pose. Values and sources: docs/fmg-model.md, section 4.
"""

from __future__ import annotations

import numpy as np

#: Stiffness of the band's loop against circumference growth (N/m): a 4-5 cm elastic
#: hook-and-loop band carries about 10-30 N at 50 % stretch of a 0.3 m loop (70-200 N/m),
#: in series with the arm's soft-tissue ring (about 1,000 N/m for 5-10 mm of tissue at
#: E ~ 20 kPa under a 5 cm band). Range 50-400 N/m; not measured on the paper's device.
K_BAND_N_PER_M = 120.0
#: Stiffness of a strap column along its length (N/m): the webbing itself is stiff, but it
#: is sewn to the elastic back panel (``K_HOLDER_N_PER_M``'s 100 N/m harness) and pulls it
#: along with the tissue under it; range 50-500 N/m, not measured on the paper's device.
K_STRAP_N_PER_M = 150.0
#: Whether the skin the girdle drags under the strap lengthens it (the bulge always does):
#: ``True`` treats the strap as a strip anchored on the torso, so the shoulder's top moving
#: out under it stretches it like a muscle thickening there; ``False`` is a strap that rides
#: with the skin, stretched only by the tissue thickening under it. ``benchmarks/fmg_probe.py
#: --strap-stretch`` compares them (docs/fmg-model.md, section 8).
STRAP_STRETCH_FROM_SKIN = True
#: Coefficient of friction between strap and skin in the capstan relation: a stretch at one
#: button raises the tension at another by ``exp(-MU |theta|)``, theta the wrap angle between
#: them. 0 is a strap whose tension evens out along its column (it slides over the skin);
#: textile on skin about 0.2-0.6, higher on moist skin (Derler & Gerhardt 2012, Tribol Lett
#: 45:1, a review).
STRAP_FRICTION_MU = 0.0
#: Length of band or strap whose load a button's dome takes (m): the 9.5 mm dome plus the
#: holder bridging down to the skin on either side; 1-3 cm.
BUTTON_CONTACT_M = 0.02
#: Muscles whose (belly) path crosses the band's plane within this distance of the humerus's
#: axis are in the arm's cross-section there (the upper arm's skin radius is 4-5 cm).
RING_RADIUS_M = 0.07
#: Strap buttons farther apart than this across the strap are in different columns.
COLUMN_GAP_M = 0.01


class HolderTension:
    """Force each button gets from its holder's stretch, for one donning.

    Args:
        button_pos: donned button centres in the world at the reference pose (N, 3).
        button_normal: their inward normals there (N, 3).
        section: each button's section.
        seg_a, seg_b: the muscles' belly path segments at the reference pose, (S, 3) each.
        seg_muscle: each segment's muscle index, (S,).
        max_force_n: F0 of every muscle (n_muscles,).
        shoulder, elbow: the humerus's axis end points at the reference pose (3,) each.
    """

    def __init__(
        self,
        button_pos: np.ndarray,
        button_normal: np.ndarray,
        section: tuple[str, ...],
        seg_a: np.ndarray,
        seg_b: np.ndarray,
        seg_muscle: np.ndarray,
        max_force_n: np.ndarray,
        shoulder: np.ndarray,
        elbow: np.ndarray,
    ) -> None:
        n = len(button_pos)
        sec = np.asarray(section)
        self.band = np.flatnonzero(sec == "arm_band")
        # Band: its plane through the buttons' mean, normal to the humerus's axis.
        axis = (elbow - shoulder) / np.linalg.norm(elbow - shoulder)
        self.ring_share = np.zeros(len(max_force_n))
        self.band_radius_m = 0.0
        if len(self.band):
            centre = shoulder + ((button_pos[self.band].mean(0) - shoulder) @ axis) * axis
            radial = button_pos[self.band] - centre
            radial -= np.outer(radial @ axis, axis)
            self.band_radius_m = float(np.linalg.norm(radial, axis=1).mean())
            in_ring = ring_muscles(
                seg_a, seg_b, seg_muscle, len(max_force_n), centre, axis, RING_RADIUS_M
            )
            area = np.where(in_ring, max_force_n, 0.0)
            self.ring_share = area / max(area.sum(), 1e-12)
        # Strap columns: wrap angle and radius of curvature at each button.
        self.strap_columns = strap_columns(button_pos, button_normal, sec == "shoulder_strap")
        self.wrap_rad = np.zeros(n)
        self.radius_m = np.full(n, np.inf)
        # Wrap angle from each column's first button to each button (rad), for the friction.
        self.arc_rad = np.zeros(n)
        for col in self.strap_columns:
            self.wrap_rad[col], self.radius_m[col] = wrap_geometry(
                button_pos[col], button_normal[col]
            )
            self.arc_rad[col] = np.r_[0.0, np.cumsum(turn_angles(button_normal[col]))]
        if len(self.band):
            self.radius_m[self.band] = self.band_radius_m

    def band_growth_m(self, bulge_m: np.ndarray) -> np.ndarray:
        """The band loop's circumference growth (m), (T,), from every muscle's bulge (T, M)."""
        return 2.0 * np.pi * (bulge_m @ self.ring_share)

    def strap_stretch_m(self, surface_out_m: np.ndarray) -> list[np.ndarray]:
        """The lengthening (m) each strap column's buttons feel, (T, buttons of the column)
        each, from the outward surface displacement under every button (T, N): the column's
        whole stretch at every button, attenuated by ``STRAP_FRICTION_MU`` over the wrap
        between where it arises and where it is felt."""
        out = []
        for col in self.strap_columns:
            if STRAP_FRICTION_MU == 0.0:  # the same stretch everywhere: one sum per column
                whole = surface_out_m[:, col] @ self.wrap_rad[col]
                out.append(np.repeat(whole[:, None], len(col), axis=1))
                continue
            arc = self.arc_rad[col]
            reach = np.exp(-STRAP_FRICTION_MU * np.abs(arc[:, None] - arc[None, :]))
            out.append((surface_out_m[:, col] * self.wrap_rad[col]) @ reach.T)
        return out

    def forces_n(
        self, bulge_m: np.ndarray, button_bulge_m: np.ndarray, skin_out_m: np.ndarray
    ) -> np.ndarray:
        """Added button force (N), (T, N), from the holders' stretch.

        Args:
            bulge_m: thickness change of every muscle from rest (T, n_muscles).
            button_bulge_m: the muscles' thickness change under every button (T, N).
            skin_out_m: outward displacement of the skin under every button by the bones
                that drag it (T, N); it stretches the strap if ``STRAP_STRETCH_FROM_SKIN``.
        """
        out = np.zeros_like(button_bulge_m)
        lever = BUTTON_CONTACT_M / self.radius_m
        if len(self.band):
            growth = self.band_growth_m(bulge_m)
            out[:, self.band] = K_BAND_N_PER_M * growth[:, None] * lever[self.band]
        surface_out = button_bulge_m + skin_out_m if STRAP_STRETCH_FROM_SKIN else button_bulge_m
        for col, stretch in zip(self.strap_columns, self.strap_stretch_m(surface_out), strict=True):
            out[:, col] = K_STRAP_N_PER_M * stretch * lever[col]
        return out


def ring_muscles(
    seg_a: np.ndarray,
    seg_b: np.ndarray,
    seg_muscle: np.ndarray,
    n_muscles: int,
    centre: np.ndarray,
    axis: np.ndarray,
    radius_m: float,
) -> np.ndarray:
    """Which of ``n_muscles`` muscles (bool each) have a path segment crossing the plane
    through ``centre`` normal to ``axis`` within ``radius_m`` of the axis."""
    sa, sb = (seg_a - centre) @ axis, (seg_b - centre) @ axis
    cross = (sa * sb <= 0.0) & (sa != sb)
    u = np.where(cross, sa / np.where(sa != sb, sa - sb, 1.0), 0.0)
    p = seg_a + u[:, None] * (seg_b - seg_a) - centre
    off_axis = np.linalg.norm(p - np.outer(p @ axis, axis), axis=1)
    hit = np.zeros(n_muscles, bool)
    hit[seg_muscle[cross & (off_axis < radius_m)]] = True
    return hit


def strap_columns(pos: np.ndarray, normal: np.ndarray, on_strap: np.ndarray) -> list[np.ndarray]:
    """The strap's buttons split into columns (each in layout order, back to front).

    The buttons' normals all lie across the strap's length; the strap's width runs along the
    normal of that plane (the arc's axis), and a gap of ``COLUMN_GAP_M`` along it separates
    columns.
    """
    idx = np.flatnonzero(on_strap)
    if len(idx) < 2:
        return [idx] if len(idx) else []
    arc_axis = np.cross(normal[idx[0]], normal[idx[-1]])
    if np.linalg.norm(arc_axis) < 1e-9:
        raise ValueError("strap buttons' normals are parallel: no arc over the shoulder")
    across = pos[idx] @ (arc_axis / np.linalg.norm(arc_axis))
    order = np.argsort(across, kind="stable")
    breaks = np.flatnonzero(np.diff(across[order]) > COLUMN_GAP_M) + 1
    return [np.sort(idx[g]) for g in np.split(order, breaks)]


def wrap_geometry(pos: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wrap angle (rad) each button of a column stands for and the local radius (m) there.

    Between neighbours the strip turns by the angle between their normals over their
    distance; a button stands for half of each turn beside it (an end button, twice its one
    half, as if the strip went on as far again).
    """
    if len(pos) < 2:
        raise ValueError("a strap column needs at least 2 buttons to have a curvature")
    turn = turn_angles(normal)
    gap = np.linalg.norm(pos[1:] - pos[:-1], axis=1)
    half = np.r_[turn[0], turn] / 2 + np.r_[turn, turn[-1]] / 2
    span = np.r_[gap[0], gap] / 2 + np.r_[gap, gap[-1]] / 2
    return half, span / np.maximum(half, 1e-9)


def turn_angles(normal: np.ndarray) -> np.ndarray:
    """Angle (rad) the strip turns between each pair of neighbouring buttons, from their
    normals (K, 3) -> (K - 1,)."""
    cos = np.clip((normal[:-1] * normal[1:]).sum(1), -1.0, 1.0)
    return np.arccos(cos)
