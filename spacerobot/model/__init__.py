"""Robot models.  The spatial free-floating chain (beyond.md §B6) lives here; the planar model
stays in spacerobot.model.params / spacerobot.model.robot until the package layout moves (issue 17).

Public API::

    from spacerobot.model import SpatialBody, SpatialLink, SpatialParams, SpatialRobot, load_spatial_urdf
"""
from .spatial_params import SpatialBody, SpatialLink, SpatialParams
from .spatial_robot import SpatialRobot
from .spatial_urdf import load_spatial_urdf

__all__ = ["SpatialBody", "SpatialLink", "SpatialParams", "SpatialRobot", "load_spatial_urdf"]
