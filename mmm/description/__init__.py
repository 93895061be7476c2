"""Arm descriptions: the mmm annotation schema, URDF reading, composition, bundled arms.

:func:`describe` turns an annotated URDF (and optional TOML sidecar) into an
:class:`ArmDescription`; :func:`compose_description` mounts a micro URDF on a macro URDF.
The kinematics layer (:class:`mmm.Arm`, :func:`mmm.load`, :func:`mmm.compose`) is built on it.
"""

from .annotations import (
    NAMESPACE,
    Annotations,
    ArmSpec,
    FlexibleSpec,
    JointSpec,
    parse_sidecar,
    parse_urdf_annotations,
)
from .compose import MOUNT_JOINT, compose_description
from .describe import build_description, describe
from .model import ArmDescription, FlexibleLink, JointInfo
from .named import compose_named, describe_named
from .resources import bundled, bundled_names
from .robots import COMPOSED, RobotEntry, resolve, robots
from .urdf import LinkInertial, UrdfTree, example_robot_data_dir

__all__ = [
    "COMPOSED",
    "MOUNT_JOINT",
    "NAMESPACE",
    "Annotations",
    "ArmDescription",
    "ArmSpec",
    "FlexibleLink",
    "FlexibleSpec",
    "JointInfo",
    "JointSpec",
    "LinkInertial",
    "RobotEntry",
    "UrdfTree",
    "build_description",
    "bundled",
    "bundled_names",
    "compose_description",
    "compose_named",
    "describe",
    "describe_named",
    "example_robot_data_dir",
    "parse_sidecar",
    "parse_urdf_annotations",
    "resolve",
    "robots",
]
