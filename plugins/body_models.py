"""The built-in body models (``paper-22``, ``neck-25``), a built-in plugin.

The models themselves live in :mod:`stratapose.body.models`; this module registers them.
``Paper22`` stays importable from here (the 0.1 import path).
"""

from __future__ import annotations

from stratapose.body.models.neck25 import Neck25
from stratapose.body.models.paper22 import Paper22
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.records import BodyModelRecord

__all__ = ["Paper22", "Neck25", "stratapose_register_body_models"]


@hookimpl
def stratapose_register_body_models():
    return [BodyModelRecord(name="paper-22", factory=Paper22,
                            description="22 parameters: torso 6 DOF + hand/foot targets and swivels, two-bone IK"),
            BodyModelRecord(name="neck-25", factory=Neck25,
                            description="paper-22 and a head rotation about the neck (25 parameters, a head part)")]
