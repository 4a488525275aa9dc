"""Batched Forward Dynamics Compliance Control (thesis chapter 4, section 5.2): robots, kinematics,
virtual dynamics, IK mappings and the mapping studies. See docs/fdcc.md."""

from .mappings import BoundMapping, Mapping, make_mapping
from .robot import SHIPPED_ROBOTS, Kinematics, Robot, load_robot
from .urdf import ChainSpec, URDFError, parse_urdf, parse_urdf_file
from .spd import solve_spd
from .virtual_model import BodyInertias, LinkMassModel, VirtualModel, crba, virtual_body_inertias

__all__ = [
    "BodyInertias", "BoundMapping", "ChainSpec", "Kinematics", "LinkMassModel", "Mapping", "Robot", "SHIPPED_ROBOTS",
    "URDFError", "VirtualModel", "crba", "load_robot", "make_mapping", "parse_urdf", "parse_urdf_file",
    "solve_spd", "virtual_body_inertias",
]
