"""Robot models.  The spatial free-floating chain (docs/theory.md §10) lives here; the planar model
is in spacerobot.model.params / spacerobot.model.robot.

Public API::

    from spacerobot.model import SpatialBody, SpatialLink, SpatialParams, SpatialRobot, load_spatial_urdf
"""
from .spatial_params import SpatialBody, SpatialLink, SpatialParams
from .spatial_robot import SpatialRobot
from .spatial_urdf import load_spatial_urdf

__all__ = ["SpatialBody", "SpatialLink", "SpatialParams", "SpatialRobot", "load_spatial_urdf"]
