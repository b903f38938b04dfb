"""The 32 FSR sites of the FMG device: where each push button sits, on which body.

As in the paper (Section III-A): 18 buttons on the back segment of the harness over
infraspinatus and the posterior trapezius (a 3 x 6 grid), 10 along the shoulder strap over
the upper trapezius (2 x 5) and 4 on the upper-arm band over the triceps (2 x 2). Numbering
(1-based, as the paper's Table IV): 1-18 harness back, row by row from the top, medial to
lateral; 19-28 strap, medial column then lateral column, posterior to anterior; 29-32 band,
proximal row then distal row, medial to lateral. See docs/fmg-model.md and docs/fmg-layout.png.

The sites are data: ``assets/mjcf/fmg_device/fmg_device.xml`` holds one body per section,
whose sites are expressed in the frame of the MyoArm body that carries the section (torso
for the harness and strap, humerus_r for the band). Each site is a spherical button at a
skin point; its z axis is the inward skin normal. :func:`design_layout` derives these
points from MyoArm's bone meshes (it wrote the XML; a test keeps both in agreement).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from twin.body.myoarm import compile_quietly
from twin.paths import MJCF_DIR

N_FSR = 32
DEVICE_XML = MJCF_DIR / "fmg_device" / "fmg_device.xml"
#: Section body in the device MJCF -> MyoArm body that carries it.
SECTION_CARRIER: dict[str, str] = {
    "harness_back": "torso",
    "shoulder_strap": "torso",
    "arm_band": "humerus_r",
}
SITE_PREFIX = "fmg/"
#: Push-button dome radius (m): the A301 sensing area is 9.53 mm across.
BUTTON_RADIUS_M = 0.006

# Design parameters (MyoArm's own world at qpos0: X to the person's left, Y backwards, Z up).
#: Harness grid columns (lateral, m) and rows (height, m): medial trapezius to the lateral
#: infraspinous fossa, scapular spine down to the mid fossa.
_BACK_X = np.linspace(-0.03, -0.145, 6)
_BACK_Z = np.array([1.475, 1.44, 1.405])
#: Soft tissue over the bone envelope of the back (infraspinatus + subcutis), m.
_BACK_TISSUE_M = 0.022
#: Strap arc: centre of curvature of the shoulder top (y, z) and, per column, x and radius.
_STRAP_CENTRE_YZ = np.array([0.11, 1.50])
_STRAP_COLUMNS = ((-0.075, 0.060), (-0.11, 0.048))
_STRAP_ANGLES_DEG = np.array([70.0, 45.0, 20.0, -5.0, -30.0])
#: Band: fraction of the shoulder-elbow distance, skin radius from the reference UAC (0.28 m,
#: the paper's training participant), angular and axial spacing.
_BAND_FRACTION = 0.45
_BAND_RADIUS_M = 0.28 / (2 * np.pi)
_BAND_ANGLES_DEG = np.array([-22.0, 22.0])
_BAND_OFFSETS_M = np.array([0.018, -0.018])


@dataclass
class FsrLayout:
    """Nominal FSR sites, N_FSR rows, in the frames of their carrier bodies.

    Attributes:
        names: site names ``fsr01`` .. ``fsr32``.
        section: section of each site (``harness_back``, ``shoulder_strap``, ``arm_band``).
        carrier: MyoArm body carrying each site.
        pos_local: button centre at the skin (m), (N_FSR, 3), carrier frame.
        normal_local: inward skin normal (unit), (N_FSR, 3), carrier frame.
    """

    names: tuple[str, ...]
    section: tuple[str, ...]
    carrier: tuple[str, ...]
    pos_local: np.ndarray
    normal_local: np.ndarray

    def __post_init__(self) -> None:
        if len(self.names) != N_FSR or self.pos_local.shape != (N_FSR, 3):
            raise ValueError(f"an FMG layout has {N_FSR} sites, got {len(self.names)}")

    def indices(self, section: str) -> np.ndarray:
        """Indices of the sites of one section."""
        return np.array([i for i, s in enumerate(self.section) if s == section])


def mesh_geoms(
    model: mujoco.MjModel, data: mujoco.MjData, bodies: tuple[str, ...]
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """World vertices (V, 3) and faces (F, 3) of each mesh geom of ``bodies`` at the
    current pose."""
    ids = {model.body(b).id for b in bodies}
    for g in range(model.ngeom):
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or model.geom_bodyid[g] not in ids:
            continue
        mid = model.geom_dataid[g]
        v = model.mesh_vert[
            model.mesh_vertadr[mid] : model.mesh_vertadr[mid] + model.mesh_vertnum[mid]
        ]
        f = model.mesh_face[
            model.mesh_faceadr[mid] : model.mesh_faceadr[mid] + model.mesh_facenum[mid]
        ]
        yield v @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g], f


def mesh_vertices(
    model: mujoco.MjModel, data: mujoco.MjData, bodies: tuple[str, ...]
) -> np.ndarray:
    """World vertices of the mesh geoms of ``bodies`` at the current pose."""
    return np.concatenate([v for v, _ in mesh_geoms(model, data, bodies)])


def _back_surface(verts: np.ndarray) -> np.ndarray:
    """Quadratic fit y(x, z) of the posterior bone envelope (thorax + scapula), coefficients."""
    xs, zs = np.meshgrid(np.arange(0.0, -0.18, -0.01), np.arange(1.36, 1.51, 0.01))
    pts = []
    for x, z in zip(xs.ravel(), zs.ravel(), strict=True):
        sel = (np.abs(verts[:, 0] - x) < 0.01) & (np.abs(verts[:, 2] - z) < 0.01)
        if sel.any():
            pts.append((x, z, verts[sel, 1].max()))
    p = np.array(pts)
    x, z = p[:, 0], p[:, 1] - 1.44
    basis = np.stack([np.ones_like(x), x, z, x * x, x * z, z * z], axis=1)
    coef, *_ = np.linalg.lstsq(basis, p[:, 2], rcond=None)
    return coef


def design_layout() -> FsrLayout:
    """Derive the 32 sites from MyoArm's bone meshes at its reference pose (see module doc)."""
    from twin.body.myoarm import myoarm_spec

    model = compile_quietly(myoarm_spec())
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    world_pos, world_n, section = [], [], []

    coef = _back_surface(mesh_vertices(model, data, ("torso", "scapula_r", "clavicle_r")))
    for z in _BACK_Z:
        for x in _BACK_X:
            zz = z - 1.44
            y = coef @ np.array([1, x, zz, x * x, x * zz, zz * zz])
            dy_dx = coef[1] + 2 * coef[3] * x + coef[4] * zz
            dy_dz = coef[2] + coef[4] * x + 2 * coef[5] * zz
            outward = np.array([-dy_dx, 1.0, -dy_dz])
            outward /= np.linalg.norm(outward)
            world_pos.append(np.array([x, y, z]) + _BACK_TISSUE_M * outward)
            world_n.append(-outward)
            section.append("harness_back")

    cy, cz = _STRAP_CENTRE_YZ
    for x, r in _STRAP_COLUMNS:
        for phi in np.radians(_STRAP_ANGLES_DEG):
            outward = np.array([0.0, np.sin(phi), np.cos(phi)])
            world_pos.append(np.array([x, cy, cz]) + r * outward)
            world_n.append(-outward)
            section.append("shoulder_strap")

    shoulder = data.xpos[model.body("humerus_r").id]
    elbow = data.xpos[model.body("ulna_r").id]
    axis = (elbow - shoulder) / np.linalg.norm(elbow - shoulder)
    back = np.array([0.0, 1.0, 0.0])
    back = back - axis * (back @ axis)
    back /= np.linalg.norm(back)
    side = np.cross(axis, back)
    centre = shoulder + _BAND_FRACTION * (elbow - shoulder)
    for off in _BAND_OFFSETS_M:
        for psi in np.radians(_BAND_ANGLES_DEG):
            outward = np.cos(psi) * back + np.sin(psi) * side
            world_pos.append(centre - off * axis + _BAND_RADIUS_M * outward)
            world_n.append(-outward)
            section.append("arm_band")

    carrier = tuple(SECTION_CARRIER[s] for s in section)
    pos_local, n_local = [], []
    for p, n, c in zip(world_pos, world_n, carrier, strict=True):
        b = model.body(c).id
        rot = data.xmat[b].reshape(3, 3)
        pos_local.append(rot.T @ (p - data.xpos[b]))
        n_local.append(rot.T @ n)
    return FsrLayout(
        names=tuple(f"fsr{i + 1:02d}" for i in range(N_FSR)),
        section=tuple(section),
        carrier=carrier,
        pos_local=np.array(pos_local),
        normal_local=np.array(n_local),
    )


def device_xml(layout: FsrLayout) -> str:
    """The device MJCF for ``layout`` (what ``assets/mjcf/fmg_device/fmg_device.xml`` holds)."""
    lines = [
        '<mujoco model="fmg_device">',
        "  <!-- Generated by twin.fmg.layout.design_layout(); see README.md. Sites are push",
        "       buttons at the skin, z axis = inward normal, coordinates in the carrier body's",
        "       frame (harness_back, shoulder_strap: MyoArm torso; arm_band: humerus_r). -->",
        "  <default>",
        '    <default class="fsr">',
        f'      <site type="sphere" size="{BUTTON_RADIUS_M}" rgba="0.95 0.55 0.1 1" group="4"/>',
        "    </default>",
        "  </default>",
        "  <worldbody>",
    ]
    for sec, carrier in SECTION_CARRIER.items():
        lines.append(f'    <body name="{sec}">  <!-- carried by {carrier} -->')
        for i in layout.indices(sec):
            p = " ".join(f"{v:.6f}" for v in layout.pos_local[i])
            n = " ".join(f"{v:.6f}" for v in layout.normal_local[i])
            lines.append(
                f'      <site name="{layout.names[i]}" class="fsr" pos="{p}" zaxis="{n}"/>'
            )
        lines.append("    </body>")
    lines += ["  </worldbody>", "</mujoco>", ""]
    return "\n".join(lines)


def load_layout(path: Path = DEVICE_XML) -> FsrLayout:
    """Read the device MJCF into an :class:`FsrLayout` (sites in their carriers' frames).

    Raises:
        ModelResolutionError: the file is missing, or does not hold the 32 sites.
    """
    from twin.errors import ModelResolutionError

    if not Path(path).is_file():
        raise ModelResolutionError(f"FMG device model not found: {path}")
    spec = mujoco.MjSpec.from_file(str(path))
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    names, section, carrier, pos, nrm = [], [], [], [], []
    for i in range(model.nsite):
        sec = model.body(model.site_bodyid[i]).name
        if sec not in SECTION_CARRIER:
            raise ModelResolutionError(
                f"{path}: site {model.site(i).name!r} is on unknown body {sec!r}"
            )
        names.append(model.site(i).name)
        section.append(sec)
        carrier.append(SECTION_CARRIER[sec])
        pos.append(data.site_xpos[i].copy())
        nrm.append(data.site_xmat[i].reshape(3, 3)[:, 2].copy())
    order = np.argsort(names)
    if len(names) != N_FSR or [names[k] for k in order] != [
        f"fsr{i + 1:02d}" for i in range(N_FSR)
    ]:
        raise ModelResolutionError(
            f"{path}: expected sites fsr01..fsr{N_FSR}, found {sorted(names)}"
        )
    return FsrLayout(
        names=tuple(names[k] for k in order),
        section=tuple(section[k] for k in order),
        carrier=tuple(carrier[k] for k in order),
        pos_local=np.array(pos)[order],
        normal_local=np.array(nrm)[order],
    )


def attach_fmg_device(
    myoarm_spec: mujoco.MjSpec, prefix: str = "", path: Path = DEVICE_XML
) -> list[str]:
    """Put the 32 FSR sites on a MyoArm spec (harness and strap on torso, band on humerus).

    Each device section is attached as a weld-fixed, massless child body of its carrier,
    so the sites follow the body that carries them.

    Args:
        myoarm_spec: an uncompiled MyoArm spec (standalone or already inside a scene).
        prefix: the name prefix MyoArm's bodies carry in ``myoarm_spec`` ("" or "human/").
        path: the device MJCF.

    Returns:
        The names of the 32 sites in the spec, in sensor order (``{prefix}fmg/fsr01``...).
    """
    device = mujoco.MjSpec.from_file(str(path))
    for sec, carrier in SECTION_CARRIER.items():
        body = myoarm_spec.body(prefix + carrier)
        if body is None:
            from twin.errors import ModelResolutionError

            raise ModelResolutionError(
                f"the spec has no MyoArm body {prefix + carrier!r} to carry {sec}"
            )
        body.add_frame().attach_body(device.body(sec), prefix + SITE_PREFIX, "")
    return [f"{prefix}{SITE_PREFIX}fsr{i + 1:02d}" for i in range(N_FSR)]


def main() -> None:
    """Regenerate the device MJCF from the MyoArm geometry (``python -m twin.fmg.layout``)."""
    DEVICE_XML.write_text(device_xml(design_layout()))
    print(f"wrote {DEVICE_XML}")


if __name__ == "__main__":
    main()
