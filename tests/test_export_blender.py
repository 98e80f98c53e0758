"""Slow, optional: the BVH export imported by Blender itself (``bpy``, headless), with the
settings docs/export.md gives (File > Import > Motion Capture (.bvh): scale 0.01, forward -Z,
up Y), then converted to FBX by Blender's exporter and imported again. Every bone's head at
every frame must be the tracked joint within 1 mm, in Blender's Z-up world (which, for a Z-up
scene, is the scene's world).

``bpy`` lives in a virtual environment of its own (it pins its own Python and NumPy), never
in the test extra: point ``STRATAPOSE_BLENDER_PYTHON`` at its interpreter, e.g. after
``python3.11 -m venv ~/venv-bpy && ~/venv-bpy/bin/pip install "bpy>=4.1,<4.3"``.
"""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest

from export_helpers import JOINTS15, read_poses, tracked_take
from stratapose.cli import main

pytestmark = pytest.mark.slow

SCRIPT = r'''
import json, sys
import bpy

bvh_path, fbx_path, out_json, n = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])


def heads(obj):
    scene = bpy.context.scene
    frames = []
    for f in range(1, n + 1):
        scene.frame_set(f)
        frames.append({b.name: list(obj.matrix_world @ b.head) for b in obj.pose.bones})
    return frames


bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(filepath=bvh_path, global_scale=0.01, axis_forward="-Z", axis_up="Y",
                        rotate_mode="NATIVE", update_scene_fps=True, update_scene_duration=True)
arm = bpy.context.selected_objects[0]
scene = bpy.context.scene
result = {"fps": scene.render.fps / scene.render.fps_base, "bvh": heads(arm)}
bpy.ops.export_scene.fbx(filepath=fbx_path, use_selection=True, add_leaf_bones=False, bake_anim=True)
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.fbx(filepath=fbx_path)
arm = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"][0]
result["fbx"] = heads(arm)
with open(out_json, "w") as fh:
    json.dump(result, fh)
'''


@pytest.fixture(scope="module")
def blender_python() -> str:
    python = os.environ.get("STRATAPOSE_BLENDER_PYTHON")
    if not python:
        pytest.skip("STRATAPOSE_BLENDER_PYTHON is not set (a Python with bpy in a virtual environment of its own)")
    try:
        subprocess.run([python, "-c", "import bpy"], check=True, capture_output=True, timeout=300)
    except (OSError, subprocess.SubprocessError) as exc:
        pytest.skip(f"STRATAPOSE_BLENDER_PYTHON={python} cannot import bpy ({exc})")
    return python


def test_blender_imports_bvh_and_converts_to_fbx(blender_python, tmp_path_factory, tmp_path):
    _, out = tracked_take(tmp_path_factory)
    dest = tmp_path / "bvh"
    assert main(["export", str(out), "--format", "bvh", "--person", "bob", "-o", str(dest)]) == 0
    script = tmp_path / "check.py"
    script.write_text(SCRIPT)
    frames, joints = read_poses(out / "poses.jsonl")
    result_path = tmp_path / "result.json"
    subprocess.run([blender_python, str(script), str(dest / "bob.bvh"), str(tmp_path / "bob.fbx"), str(result_path),
                    str(len(frames))], check=True, capture_output=True, timeout=600)
    result = json.loads(result_path.read_text())
    assert result["fps"] == pytest.approx(25.0)
    for key in ("bvh", "fbx"):
        for k, bones in enumerate(result[key]):
            assert set(bones) == set(JOINTS15) | {"neck"}
            for name, head in bones.items():
                want = joints["bob"][k, JOINTS15.index("thorax" if name == "neck" else name)]
                assert np.linalg.norm(np.array(head) - want) < 1e-3, (key, k, name)
