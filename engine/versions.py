"""Versions of stratapose and its dependencies (``stratapose info``, ``run.json``)."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from stratapose import __version__

DEPENDENCIES = ("numpy", "opencv-python-headless", "pyopencl", "pocl-binary-distribution", "pluggy", "tqdm")


def package_versions() -> dict[str, str]:
    """``{"stratapose": ..., <dependency>: version or "not installed"}``."""
    out = {"stratapose": __version__}
    for name in DEPENDENCIES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out
