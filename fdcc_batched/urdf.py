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

SUPPORTED_MOVABLE = ("revolute", "continuous")
# joint types a hold value can pin (folded into a fixed transform); floating/planar can only be held off-path
HOLDABLE = ("revolute", "continuous", "prismatic")
URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


class URDFError(ValueError):
    """A URDF that cannot be turned into a supported serial chain."""


@dataclass(frozen=True)
class ChainSpec:
    """A serial chain of ``n`` revolute or continuous joints from a base link to an end-effector link.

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
        lower / upper: ``(n,)`` position limits (rad); ``-inf`` / ``+inf`` for continuous joints;
            velocity ``(n,)`` (rad/s); effort ``(n,)`` (N m).
        continuous: ``(n,)`` whether each movable joint is a URDF ``continuous`` joint (no position limits).
        sample_lower / sample_upper: ``(n,)`` range (rad) for sampling configurations: the limits of a
            revolute joint, ``continuous_range`` (default ``[-pi, pi]``) for a continuous one.
        held: every joint held at a constant value instead of being controlled, name -> value (rad or m):
            movable joints off the base-to-end-effector path (a gripper's fingers, ...), which do not move
            the end effector, and path joints named in ``hold`` (folded into the fixed transforms).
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
    continuous: tuple[bool, ...] = ()
    sample_lower: np.ndarray | None = None
    sample_upper: np.ndarray | None = None
    held: dict[str, float] | None = None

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
    mimic: tuple[str, float, float] | None  # (joint, multiplier, offset)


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
        out = np.array([float(v) for v in raw], dtype=np.float64)
    except ValueError as exc:
        raise URDFError(f"{what}: expected {n} numbers, got {text!r}") from exc
    # float() accepts "nan" and "inf": a NaN axis would even pass the zero-norm check (NaN < eps is False)
    if not np.all(np.isfinite(out)):
        raise URDFError(f"{what}: expected {n} finite numbers, got {text!r}")
    return out


def _number(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError as exc:
        raise URDFError(f"{what}={text!r} is not a number") from exc
    if math.isnan(v):
        raise URDFError(f"{what}={text!r}: expected a number, got NaN")
    return v


def _parse_joint(el: ET.Element) -> _Joint:
    name = el.get("name")
    jtype = el.get("type")
    if not name or not jtype:
        raise URDFError(f"<joint> needs name and type attributes, got {el.attrib}")
    if jtype not in URDF_JOINT_TYPES:
        raise URDFError(f"joint {name!r}: unknown type {jtype!r}; URDF joint types are {URDF_JOINT_TYPES}")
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
                limit[key] = _number(limit_el.get(key), f"joint {name!r}: limit {key}")
        for key in ("velocity", "effort"):
            if key in limit and limit[key] < 0:
                raise URDFError(f"joint {name!r}: limit {key} must be >= 0, got {limit[key]}")
    mimic_el = el.find("mimic")
    mimic = None
    if mimic_el is not None:
        if not mimic_el.get("joint"):
            raise URDFError(f"joint {name!r}: <mimic> needs a joint attribute, got {mimic_el.attrib}")
        mult = _number(mimic_el.get("multiplier", "1"), f"joint {name!r}: mimic multiplier")
        off = _number(mimic_el.get("offset", "0"), f"joint {name!r}: mimic offset")
        if not (math.isfinite(mult) and math.isfinite(off)):
            raise URDFError(f"joint {name!r}: mimic multiplier/offset must be finite, got {mult}, {off}")
        mimic = (mimic_el.get("joint"), mult, off)
    return _Joint(name, jtype, parent.get("link"), child.get("link"), T, axis, limit, mimic)


def _unit_axis(j: _Joint, source: str) -> np.ndarray:
    norm = float(np.linalg.norm(j.axis))
    if norm < 1e-12:
        raise URDFError(f"{source}: joint {j.name!r} has a zero axis")
    return j.axis / norm


def _held_transform(j: _Joint, value: float, source: str) -> np.ndarray:
    """``T_parent_child`` of joint ``j`` held at ``value`` (rad for revolute/continuous, m for prismatic)."""
    if j.type not in HOLDABLE:
        raise URDFError(f"{source}: joint {j.name!r} of type {j.type!r} cannot be held; holdable are {HOLDABLE}")
    axis = _unit_axis(j, source)
    M = np.eye(4)
    if j.type == "prismatic":
        M[:3, 3] = axis * value
    else:  # Rodrigues
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        M[:3, :3] = np.eye(3) + math.sin(value) * K + (1.0 - math.cos(value)) * (K @ K)
    return j.T @ M


def parse_urdf(text: str, ee_link: str | None = None, source: str = "<string>",
               hold: dict[str, float] | None = None,
               continuous_range: tuple[float, float] = (-math.pi, math.pi)) -> ChainSpec:
    """Parse URDF text into a validated :class:`ChainSpec` ending at ``ee_link``.

    URDFs as arms ship them: movable joints that branch off the base-to-end-effector path (a gripper's
    fingers, a camera pan joint) do not move the end effector; they are held at ``hold.get(name, 0.0)``
    and reported in ``ChainSpec.held``. ``continuous`` joints are controlled like revolute ones without
    position limits. Mimic joints off the path are held (at ``multiplier * held(source) + offset``); a
    mimic joint on the path is refused (its coupling would change the chain's DoF). Visual and collision
    geometry (``package://`` meshes) is never read.

    Args:
        text: URDF XML.
        ee_link: end-effector link; ``None`` takes the tree's single leaf.
        source: where the text came from, for error messages.
        hold: joint name -> constant value (rad, or m for prismatic). Off-path joints default to 0; a path
            joint named here is folded into the fixed transforms (e.g. a prismatic finger when ``ee_link``
            is the fingertip).
        continuous_range: ``(low, high)`` rad, the sampling range of continuous joints.

    Raises:
        URDFError: malformed XML; a non-finite number (named by its element); a link with two parents or
            no unique root; an unknown ``ee_link`` or ``hold`` joint; joint types other than
            revolute/continuous/fixed on the path (unless held); a mimic joint on the path; revolute joints
            without ``lower``/``upper`` limits; a zero axis.
    """
    hold = dict(hold or {})
    lo_c, hi_c = (float(v) for v in continuous_range)
    if not (math.isfinite(lo_c) and math.isfinite(hi_c) and lo_c < hi_c):
        raise URDFError(f"continuous_range must be finite (low, high) with low < high, got {continuous_range}")
    for name, value in hold.items():
        if not math.isfinite(float(value)):
            raise URDFError(f"hold[{name!r}] must be finite, got {value}")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise URDFError(f"{source}: not valid XML ({exc})") from exc
    if root.tag != "robot":
        raise URDFError(f"{source}: expected a <robot> root element, got <{root.tag}>")
    links = [el.get("name") for el in root.findall("link")]
    if any(not link for link in links):
        raise URDFError(f"{source}: every <link> needs a name attribute")
    joints = [_parse_joint(el) for el in root.findall("joint")]
    unknown_hold = sorted(set(hold) - {j.name for j in joints})
    if unknown_hold:
        raise URDFError(f"{source}: hold names joints {unknown_hold} that the URDF does not have")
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
    by_name = {j.name: j for j in joints}
    held: dict[str, float] = {}
    # off-path movable joints never move the end effector: held (mimics after the joints they follow)
    off_path = [j for j in joints if j.name not in on_path and j.type != "fixed"]
    for j in sorted(off_path, key=lambda j: j.mimic is not None):
        if j.mimic is not None and j.name not in hold:
            src, mult, off = j.mimic
            if src not in by_name:
                raise URDFError(f"{source}: joint {j.name!r} mimics unknown joint {src!r}")
            held[j.name] = mult * held.get(src, hold.get(src, 0.0)) + off
        else:
            held[j.name] = float(hold.get(j.name, 0.0))

    origins, axes, names, child_links, lims, cont = [], [], [], [], [], []
    pending = np.eye(4)
    for j in path:
        if j.type == "fixed":
            pending = pending @ j.T
            continue
        if j.name in hold:
            pending = pending @ _held_transform(j, float(hold[j.name]), source)
            held[j.name] = float(hold[j.name])
            continue
        if j.type not in SUPPORTED_MOVABLE:
            raise URDFError(
                f"{source}: joint {j.name!r} on the path to {ee_link!r} has type {j.type!r}; supported are "
                f"{SUPPORTED_MOVABLE} and fixed (or hold it at a value: hold={{{j.name!r}: value}})"
            )
        if j.mimic is not None:
            raise URDFError(
                f"{source}: joint {j.name!r} on the path to {ee_link!r} mimics {j.mimic[0]!r}; coupled joints are not "
                f"supported (hold it at a value: hold={{{j.name!r}: value}})"
            )
        lim = j.limit or {}
        if j.type == "continuous":
            lower, upper = -math.inf, math.inf
        else:
            if "lower" not in lim or "upper" not in lim:
                raise URDFError(f"{source}: revolute joint {j.name!r} lacks <limit lower=... upper=...>")
            lower, upper = lim["lower"], lim["upper"]
            if not (math.isfinite(lower) and math.isfinite(upper)):
                raise URDFError(f"{source}: revolute joint {j.name!r} needs finite limits, got [{lower}, {upper}] "
                                "(an unlimited joint is type 'continuous')")
            if not lower < upper:
                raise URDFError(f"{source}: joint {j.name!r} has lower limit {lower} >= upper {upper}")
        origins.append(pending @ j.T)
        pending = np.eye(4)
        axes.append(_unit_axis(j, source))
        names.append(j.name)
        child_links.append(j.child)
        cont.append(j.type == "continuous")
        lims.append((lower, upper, lim.get("velocity", math.inf), lim.get("effort", math.inf)))
    if not names:
        raise URDFError(f"{source}: no revolute or continuous joint between {base!r} and {ee_link!r}")
    lim = np.array(lims, dtype=np.float64)
    cont_arr = np.array(cont)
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
        continuous=tuple(bool(c) for c in cont),
        sample_lower=np.where(cont_arr, lo_c, lim[:, 0]),
        sample_upper=np.where(cont_arr, hi_c, lim[:, 1]),
        held=held,
    )


def parse_urdf_file(path: str | Path, ee_link: str | None = None, **kwargs) -> ChainSpec:
    """Read and parse a URDF file; see :func:`parse_urdf` (``hold``, ``continuous_range`` pass through).
    Raises ``FileNotFoundError`` for a missing file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"URDF file not found: {path}")
    return parse_urdf(path.read_text(), ee_link=ee_link, source=str(path), **kwargs)
