"""URDF parsing and validation into a serial-chain description with float64 geometry.

Every transform is built here once, in float64 numpy, from the URDF's ``xyz``/``rpy`` strings. Both the
pytorch-kinematics reference path and the fused Warp path are built from this one description, so the
two can only differ by arithmetic order.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SUPPORTED_MOVABLE = ("revolute",)


class URDFError(ValueError):
    """A URDF that cannot be turned into a supported serial chain."""


@dataclass(frozen=True)
class ChainSpec:
    """A serial chain of ``n`` revolute joints from a base link to an end-effector link.

    Fixed joints are folded into the neighbouring transforms: ``origins[i]`` is ``T_{i-1}_i`` at
    ``q_i = 0`` (from the child link of joint ``i-1``, or the base link for ``i = 0``, to the child
    link of joint ``i``), and ``T_n_E`` the fixed transform from the last joint's child link to the
    end-effector link.

    Attributes:
        name: robot name from the URDF.
        base_link / ee_link: names of the chain's root link and end-effector link.
        joint_names: ``(n,)`` movable joint names, base to tip.
        link_names: ``(n,)`` child link of each movable joint.
        origins: ``(n, 4, 4)`` float64 joint origins as above.
        axes: ``(n, 3)`` float64 unit rotation axes in each joint's child frame.
        T_n_E: ``(4, 4)`` float64.
        lower / upper: ``(n,)`` position limits (rad); velocity ``(n,)`` (rad/s); effort ``(n,)`` (N m).
        source: path of the URDF file, or ``"<string>"``.
    """

    name: str
    base_link: str
    ee_link: str
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    origins: np.ndarray
    axes: np.ndarray
    T_n_E: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    source: str

    @property
    def dof(self) -> int:
        return len(self.joint_names)


@dataclass(frozen=True)
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    T: np.ndarray
    axis: np.ndarray
    limit: dict[str, float] | None


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw (rad, ``(3,)``) to a ``(3, 3)`` rotation ``Rz(y) Ry(p) Rx(r)``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ],
        dtype=np.float64,
    )


def _floats(text: str | None, n: int, what: str, default: str) -> np.ndarray:
    raw = (text if text is not None else default).split()
    if len(raw) != n:
        raise URDFError(f"{what}: expected {n} numbers, got {text!r}")
    try:
        return np.array([float(v) for v in raw], dtype=np.float64)
    except ValueError as exc:
        raise URDFError(f"{what}: expected {n} numbers, got {text!r}") from exc


def _parse_joint(el: ET.Element) -> _Joint:
    name = el.get("name")
    jtype = el.get("type")
    if not name or not jtype:
        raise URDFError(f"<joint> needs name and type attributes, got {el.attrib}")
    parent, child = el.find("parent"), el.find("child")
    if parent is None or child is None or not parent.get("link") or not child.get("link"):
        raise URDFError(f"joint {name!r}: needs <parent link=...> and <child link=...>")
    origin = el.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None, 3, f"joint {name!r} origin xyz", "0 0 0")
    rpy = _floats(origin.get("rpy") if origin is not None else None, 3, f"joint {name!r} origin rpy", "0 0 0")
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(rpy)
    T[:3, 3] = xyz
    axis_el = el.find("axis")
    axis = _floats(axis_el.get("xyz") if axis_el is not None else None, 3, f"joint {name!r} axis", "1 0 0")
    limit_el = el.find("limit")
    limit = None
    if limit_el is not None:
        limit = {}
        for key in ("lower", "upper", "velocity", "effort"):
            if limit_el.get(key) is not None:
                try:
                    limit[key] = float(limit_el.get(key))
                except ValueError as exc:
                    raise URDFError(f"joint {name!r}: limit {key}={limit_el.get(key)!r} is not a number") from exc
    return _Joint(name, jtype, parent.get("link"), child.get("link"), T, axis, limit)


def parse_urdf(text: str, ee_link: str | None = None, source: str = "<string>") -> ChainSpec:
    """Parse URDF text into a validated :class:`ChainSpec` ending at ``ee_link``.

    Args:
        text: URDF XML.
        ee_link: end-effector link; ``None`` takes the tree's single leaf.
        source: where the text came from, for error messages.

    Raises:
        URDFError: malformed XML; a link with two parents or no unique root; an unknown ``ee_link``;
            movable joints that branch off the base-to-end-effector path (not a serial chain); joint
            types other than revolute/fixed; revolute joints without ``lower``/``upper`` limits; a zero axis.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise URDFError(f"{source}: not valid XML ({exc})") from exc
    if root.tag != "robot":
        raise URDFError(f"{source}: expected a <robot> root element, got <{root.tag}>")
    links = [el.get("name") for el in root.findall("link")]
    joints = [_parse_joint(el) for el in root.findall("joint")]
    if not joints:
        raise URDFError(f"{source}: no joints, expected a serial chain of revolute joints")
    by_child: dict[str, _Joint] = {}
    for j in joints:
        for link in (j.parent, j.child):
            if link not in links:
                raise URDFError(f"{source}: joint {j.name!r} refers to undefined link {link!r}")
        if j.child in by_child:
            raise URDFError(
                f"{source}: link {j.child!r} has two parent joints ({by_child[j.child].name!r}, {j.name!r}); "
                "expected a serial chain"
            )
        by_child[j.child] = j
    roots = [link for link in links if link not in by_child]
    if len(roots) != 1:
        raise URDFError(f"{source}: expected exactly one root link, found {roots}")
    base = roots[0]
    if ee_link is None:
        parents = {j.parent for j in joints}
        leaves = [link for link in links if link not in parents and link != base]
        if len(leaves) != 1:
            raise URDFError(f"{source}: several leaf links {leaves}; pass the end-effector link explicitly")
        ee_link = leaves[0]
    if ee_link not in links:
        raise URDFError(f"{source}: unknown end-effector link {ee_link!r}; links are {links}")

    path: list[_Joint] = []
    link = ee_link
    seen = {link}
    while link != base:
        j = by_child[link]
        path.append(j)
        link = j.parent
        if link in seen:
            raise URDFError(f"{source}: kinematic loop through link {link!r}")
        seen.add(link)
    path.reverse()
    on_path = {j.name for j in path}
    off_path_movable = [j.name for j in joints if j.name not in on_path and j.type != "fixed"]
    if off_path_movable:
        raise URDFError(
            f"{source}: not a serial chain to {ee_link!r}: movable joints {off_path_movable} branch off the "
            "base-to-end-effector path"
        )

    origins, axes, names, child_links, lims = [], [], [], [], []
    pending = np.eye(4)
    for j in path:
        if j.type == "fixed":
            pending = pending @ j.T
            continue
        if j.type not in SUPPORTED_MOVABLE:
            raise URDFError(
                f"{source}: joint {j.name!r} has type {j.type!r}; supported are {SUPPORTED_MOVABLE} and fixed"
            )
        if j.limit is None or "lower" not in j.limit or "upper" not in j.limit:
            raise URDFError(f"{source}: revolute joint {j.name!r} lacks <limit lower=... upper=...>")
        if not j.limit["lower"] < j.limit["upper"]:
            raise URDFError(f"{source}: joint {j.name!r} has lower limit {j.limit['lower']} >= upper {j.limit['upper']}")
        norm = float(np.linalg.norm(j.axis))
        if norm < 1e-12:
            raise URDFError(f"{source}: joint {j.name!r} has a zero axis")
        origins.append(pending @ j.T)
        pending = np.eye(4)
        axes.append(j.axis / norm)
        names.append(j.name)
        child_links.append(j.child)
        lims.append(
            (j.limit["lower"], j.limit["upper"], j.limit.get("velocity", math.inf), j.limit.get("effort", math.inf))
        )
    if not names:
        raise URDFError(f"{source}: no revolute joint between {base!r} and {ee_link!r}")
    lim = np.array(lims, dtype=np.float64)
    return ChainSpec(
        name=root.get("name", "robot"),
        base_link=base,
        ee_link=ee_link,
        joint_names=tuple(names),
        link_names=tuple(child_links),
        origins=np.stack(origins),
        axes=np.stack(axes),
        T_n_E=pending,
        lower=lim[:, 0],
        upper=lim[:, 1],
        velocity=lim[:, 2],
        effort=lim[:, 3],
        source=source,
    )


def parse_urdf_file(path: str | Path, ee_link: str | None = None) -> ChainSpec:
    """Read and parse a URDF file; see :func:`parse_urdf`. Raises ``FileNotFoundError`` for a missing file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"URDF file not found: {path}")
    return parse_urdf(path.read_text(), ee_link=ee_link, source=str(path))
