"""Every network of the project: the grasp agent's (grasp), the push agent's (push) and the
VPG baseline's Q networks (vpg)."""

from pushgrasp.models.grasp import (
    HEIGHT_SCALE,
    AngleActor,
    AngleCritic,
    GraspNets,
    PatchEncoder,
    PositionNet,
    QHead,
    angle_features,
    normalize_heights,
)
from pushgrasp.models.push import PushNets
from pushgrasp.models.vpg import QTrunk, VPGNets

__all__ = ["HEIGHT_SCALE", "AngleActor", "AngleCritic", "GraspNets", "PatchEncoder",
           "PositionNet", "PushNets", "QHead", "QTrunk", "VPGNets", "angle_features",
           "normalize_heights"]
