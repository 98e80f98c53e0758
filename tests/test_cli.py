from __future__ import annotations

import os
import subprocess
import sys

from stratapose import __version__
from stratapose.cli import main


def test_version_flag(capsys):
    try:
        main(["--version"])
    except SystemExit as exc:
        assert exc.code == 0
    assert __version__ in capsys.readouterr().out


def test_info_lists_opencl_and_cache(tmp_path):
    env = {**os.environ, "POCL_CACHE_DIR": str(tmp_path / "pocl")}
    out = subprocess.run(
        [sys.executable, "-m", "stratapose", "info"], capture_output=True, text=True, env=env, check=True
    ).stdout
    assert "PoCL kernel cache: " + str(tmp_path / "pocl") in out
    assert "numpy:" in out and "pyopencl:" in out


def test_no_command_is_usage_error():
    assert main([]) == 2
