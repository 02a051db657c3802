"""Generated rows do not depend on the CPU: the pinned numeric environment and portable collision shapes.

Two numeric configurations of this machine that another CPU would change are compared with the
pinned release row by row: PhysX with every vendor-dependent instruction (``rcpps``/``rsqrtps``)
turned into a trap, and the whole process on an emulated CPU model (``qemu-x86_64 -cpu Nehalem``).
The emulated run starts when the suite is collected (``conftest.py``) and runs beside the other tests.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from bench_scripts import load_bench
from scod_bench.data.release import load_release, release_entry, unpack_rows

portability = load_bench("cpu_portability")

TRAP_ROWS = [0, 1, 2, 4, 5]
"""test-id rows of each outcome (identical 0, different 1 and 4, moved 2 and 5): arm, box and table contacts."""


def _release_rows(split: str, ids: list[int]) -> dict[str, dict[str, str]]:
    entry = release_entry(load_release("v1"), split, "mini")
    rows = {}
    for f in entry["files"]:
        cols = unpack_rows(f["rows"])
        rows.update({i: {g: cols[g][k] for g in portability.DIGESTS} for k, i in enumerate(cols["id"])})
    return {f"v1/{split}/{i:06d}": rows[f"v1/{split}/{i:06d}"] for i in ids}


def _assert_rows_are_the_release(result: dict, ids: list[int]) -> None:
    assert result["returncode"] == 0, result["stderr_tail"]
    got = {r["id"]: {g: r[g] for g in portability.DIGESTS} for r in result["rows"]}
    assert got == _release_rows("test-id", ids)
    assert all(r["pinned"] for r in result["rows"])


def test_the_scene_holds_no_collision_shape_whose_contacts_depend_on_the_cpu(session):
    from scod_bench.sim.assets import non_portable_shapes
    from scod_bench.sim.layout import SceneConfig, build_layout

    kinds = set()
    for family, seed in (("apartment", 0), ("studio", 3), ("loft", 1)):
        layout = build_layout(SceneConfig(family, seed))
        session.load(layout, fresh=True)
        assert non_portable_shapes(session.env.scene) == []
        kinds |= {f.type_id for f in layout.furniture}
    assert {"table", "kitchen-counter"} & kinds  # mesh furniture took part


def test_a_box_collider_is_a_convex_mesh_of_the_box(session):
    import sapien

    from scod_bench.sim.assets import add_box_collision

    b = session.env.scene.create_actor_builder()
    add_box_collision(b, (0.1, 0.2, 0.3))
    shape = b.collision_records[0]
    assert shape.type == "convex_mesh" and tuple(shape.scale) == (0.1, 0.2, 0.3)
    mesh = sapien.physx.PhysxCollisionShapeConvexMesh(shape.filename, list(shape.scale),
                                                      sapien.physx.get_default_material())
    v = (mesh.get_vertices() * mesh.get_scale()).astype(float)
    assert np.allclose(v.min(0), [-0.1, -0.2, -0.3]) and np.allclose(v.max(0), [0.1, 0.2, 0.3]) and len(v) == 8


def test_libsapien_holds_the_vendor_dependent_instructions_the_trap_replaces():
    sites = portability.approximate_sites(portability.libsapien())
    assert sites and {name for _, _, name in sites} <= set(portability.APPROXIMATE)


def test_no_vendor_dependent_instruction_runs_while_contact_rich_rows_are_made(tmp_path):
    result = portability.run_config("trap", "test-id", TRAP_ROWS, tmp_path)
    assert result["returncode"] != 132, "an rcpps/rsqrtps instruction ran (SIGILL): " + result["stderr_tail"]
    assert int(result["sites"]) > 0 and all("lib/libsapien.so" in r["libsapien"][0] for r in result["rows"])
    _assert_rows_are_the_release(result, TRAP_ROWS)


def test_the_trap_catches_a_box_resting_on_a_box(tmp_path):
    """The check can fail: PhysX's box-box contact runs rcpps, and the trapped copy stops it."""
    code = ("import math, sapien\n"
            "s = sapien.Scene()\n"
            "b = s.create_actor_builder(); b.add_box_collision(half_size=[1, 1, 0.1]); b.build_static()\n"
            "b = s.create_actor_builder(); b.add_box_collision(half_size=[0.1, 0.05, 0.08])\n"
            "a = b.build()  # dropped tilted: it lands on an edge and tumbles\n"
            "a.set_pose(sapien.Pose([0, 0, 0.35], [math.cos(0.4), 0.6 * math.sin(0.4), 0.8 * math.sin(0.4), 0]))\n"
            "[s.step() for _ in range(200)]\n"
            "print('settled', round(float(a.get_pose().p[2]), 2))\n")
    env = dict(os.environ, **portability.trapped_copy(tmp_path))
    native = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    trapped = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert native.returncode == 0 and "settled 0.1" in native.stdout, native.stdout + native.stderr
    assert trapped.returncode in (132, -4), trapped.stdout + trapped.stderr


@pytest.mark.timeout(1800)
def test_an_emulated_nehalem_cpu_makes_the_rows_of_the_release(nehalem_run):
    if nehalem_run is None:
        pytest.fail("qemu-x86_64 is missing: run `make setup` (installs Debian's qemu-user)")
    future, rows = nehalem_run
    result = future.result()
    print(json.dumps({"wall_s": result["wall_s"], "seconds": [r["seconds"] for r in result["rows"]]}))
    _assert_rows_are_the_release(result, rows)
