"""Scene helpers of the recorder: quaternion order, mesh decimation, capsule placement."""

from __future__ import annotations

import numpy as np
import trimesh

from twin.record.scene import decimate_mesh, quat_wxyz_to_xyzw
from twin.record.trial import _capsules_along


def test_quaternion_wxyz_to_xyzw():
    q = np.array([[0.7071, 0.0, 0.0, 0.7071], [1.0, 0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(
        quat_wxyz_to_xyzw(q), [[0.0, 0.0, 0.7071, 0.7071], [0.0, 0.0, 0.0, 1.0]]
    )


def test_decimate_mesh_keeps_the_shape():
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.05)
    vert, face, normals = decimate_mesh(sphere.vertices, sphere.faces, cell_m=0.005)
    assert len(vert) < len(sphere.vertices) / 4
    assert face.max() < len(vert) and len(np.unique(face)) == len(vert)  # no dangling vertex
    radius = np.linalg.norm(vert, axis=1)
    assert np.abs(radius - 0.05).max() < 0.005  # within a cell of the surface
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    # Outward normals on a sphere centred at the origin.
    assert (np.sum(normals * vert, axis=1) > 0).mean() > 0.99


def test_capsules_point_along_their_segments():
    points = np.array([[[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.3, 0.0, -0.2], [0.3, 0.0, -0.25]]])
    start, length, quat = _capsules_along(points)
    np.testing.assert_allclose(length, [0.3, 0.2, 0.05])
    for s, n, q, end in zip(start, length, quat, points[0, 1:], strict=True):
        u, w = q[:3], q[3]
        z = np.array([0.0, 0.0, n])
        t = 2 * np.cross(u, z)
        np.testing.assert_allclose(s + z + w * t + np.cross(u, t), end, atol=1e-9)
