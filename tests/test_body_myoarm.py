"""MyoArm spec edits: the muscle-free copy the trial scene uses."""

from __future__ import annotations

import mujoco
import numpy as np

from twin.body.myoarm import compile_quietly, myoarm_spec, strip_room, without_muscles


def test_without_muscles_keeps_the_body_tree_and_drops_the_muscles() -> None:
    full = compile_quietly(strip_room(myoarm_spec()))
    lean = compile_quietly(without_muscles(strip_room(myoarm_spec())))
    assert full.nsite > 1000 and full.nu == 63 and full.npair > 0
    assert (lean.nsite, lean.nu, lean.ntendon, lean.npair) == (0, 0, 0, 0)
    for size in ("nbody", "njnt", "nq", "ngeom", "neq", "nmesh", "nexclude"):
        assert getattr(lean, size) == getattr(full, size), size
    for i in range(full.nbody):
        assert lean.body(i).name == full.body(i).name
    # The XML round trip runs at full precision: numbers come back to the last bits.
    for field in (
        "body_pos",
        "body_quat",
        "body_mass",
        "body_inertia",
        "geom_pos",
        "geom_quat",
        "geom_size",
        "jnt_range",
        "jnt_axis",
        "qpos0",
        "eq_data",
        "mesh_vert",
    ):
        np.testing.assert_allclose(getattr(lean, field), getattr(full, field), rtol=0, atol=1e-12)
    assert np.array_equal(lean.eq_active0, full.eq_active0)


def test_the_xml_writer_is_back_at_its_default_precision_afterwards() -> None:
    without_muscles(strip_room(myoarm_spec()))
    spec = mujoco.MjSpec.from_string(
        '<mujoco><worldbody><body pos="0.123456789012 0 0"/></worldbody></mujoco>'
    )
    assert 'pos="0.123457 0 0"' in spec.to_xml()
