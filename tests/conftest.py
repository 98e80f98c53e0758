"""Shared test fixtures.

Real data lives in ``../shared/data`` beside the checkout (override with
``STRATAPOSE_SHARED_DATA``). Tests that need it skip with a reason when the
folder is absent, and fail when it is present but an expected file is missing.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# test helper modules (scene_helpers.py) are imported by name from the test modules
sys.path.insert(0, str(Path(__file__).resolve().parent))
SHARED_DATA = Path(os.environ.get("STRATAPOSE_SHARED_DATA", REPO.parent / "shared" / "data"))


def shared_path(*parts: str) -> Path:
    """Path of a file under ``../shared/data``: skip when the folder is absent,
    fail (not skip) when the folder is present but this file is not."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder {SHARED_DATA} is absent (a user's clone has no ../shared)")
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.fail(f"{SHARED_DATA} is present but {path} is missing: the shared data is incomplete")
    return path


@pytest.fixture(scope="session", autouse=True)
def one_opencl_context_per_device():
    """Every in-process run of the session gets the OpenCL context (and queue) first made for
    its ``(device, threads)``, so the kernels are built once per device for the session, not
    once per run (about 0.2 s each; the programs are cached per context,
    :mod:`stratapose.backends.opencl`). Subprocesses make their own, as a user's runs do."""
    import stratapose.backends.compute as compute

    made: dict[tuple, object] = {}
    fresh = compute.opencl_compute

    def opencl_compute(device: str | None = None, threads: int | None = None):
        key = (device, threads)
        if key not in made:
            made[key] = fresh(device, threads)
        return made[key]

    patch = pytest.MonkeyPatch()
    patch.setattr(compute, "opencl_compute", opencl_compute)
    yield
    patch.undo()


@pytest.fixture(scope="session")
def numpy_take(tmp_path_factory) -> tuple[Path, Path]:
    """``(scene, ref)``: a 12-frame, 3-camera 160x120 synth take and its uninterrupted
    in-process ``track`` with ``take_helpers.NUMPY_TAKE_ARGS`` (``ref/poses.jsonl``), made once
    for the session. Tests that change the scene work on a copy."""
    from stratapose.cli import main
    from take_helpers import NUMPY_TAKE_ARGS, NUMPY_TAKE_FRAMES

    root = tmp_path_factory.mktemp("numpy_take")
    scene, ref = root / "s", root / "ref"
    assert main(["synth", str(scene), "--num-frames", str(NUMPY_TAKE_FRAMES), "--cameras", "3", "--size",
                 "160x120", "--no-progress"]) == 0
    assert main(["track", str(scene), "-o", str(ref), *NUMPY_TAKE_ARGS]) == 0
    return scene, ref


@pytest.fixture
def shared():
    """Fixture: ``shared("real", "surrey-bluescreen", "cam0.png") -> Path`` (see :func:`shared_path`)."""
    return shared_path


def write_dist_info(site: Path, dist: str, version: str, entries: dict[str, str]) -> Path:
    """A ``*.dist-info`` folder in ``site`` declaring ``entries`` (entry-point name -> module)
    in the group ``stratapose``: to ``importlib.metadata`` an installed distribution once
    ``site`` is on ``sys.path``."""
    info = site / f"{dist.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    lines = "".join(f"{name} = {module}\n" for name, module in entries.items())
    (info / "entry_points.txt").write_text(f"[stratapose]\n{lines}")
    return info


@pytest.fixture
def dist_info():
    """Fixture: ``dist_info(site, dist, version, {entry: module})`` (see :func:`write_dist_info`)."""
    return write_dist_info
