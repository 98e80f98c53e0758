"""The built-in body models (``paper-22``), a built-in plugin.

The models themselves live in :mod:`stratapose.body.models`; this module registers them.
``Paper22`` stays importable from here (the 0.1 import path).
"""

from __future__ import annotations

from stratapose.body.models.paper22 import Paper22
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.records import BodyModelRecord

__all__ = ["Paper22", "stratapose_register_body_models"]


@hookimpl
def stratapose_register_body_models():
    return [BodyModelRecord(name="paper-22", factory=Paper22,
                            description="22 parameters: torso 6 DOF + hand/foot targets and swivels, two-bone IK")]
