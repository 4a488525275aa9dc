"""Assembly parts: solid description, visual mesh, SDF on a device and contact sample points.

A part is either built from primitives (fast analytic SDF) or loaded from a triangle mesh (exact BVH
queries of the mesh, or a sampled SDF grid for coarse parts). Both give a watertight visual mesh (primitives through manifold3d's exact CSG), from which the
contact samples are drawn: evenly spread surface points plus points along sharp edges (rims, corners),
so edge-to-edge contact is caught. Samples are grouped into small spatial clusters with a bounding
sphere for the kernels' broad phase.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field

import numpy as np
import trimesh
import warp as wp

from warp_assembly.geometry.sdf import GRID_MARGIN, SdfShape, mesh_sdf_grid_kernel, sdf_eval_kernel

_KINDS = {"box": 0, "cylinder": 1}
MAX_GRID_CELLS = 64**3 * 8  # 8 MiB of float32 per part and device
_OPS = {"union": 0, "subtract": 1}


@dataclass(frozen=True)
class Primitive:
    """A box or a cylinder placed in the part frame.

    ``size``: box full extents ``(lx, ly, lz)`` m; cylinder ``(radius, length)`` m along local z.
    ``pos`` (3,) m and ``quat`` ``(qw, qx, qy, qz)`` place it; ``op`` is ``union`` or ``subtract``.
    """

    kind: str
    size: tuple
    pos: tuple = (0.0, 0.0, 0.0)
    quat: tuple = (1.0, 0.0, 0.0, 0.0)
    op: str = "union"

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise ValueError(f"primitive kind must be one of {sorted(_KINDS)}, got {self.kind!r}")
        if self.op not in _OPS:
            raise ValueError(f"primitive op must be one of {sorted(_OPS)}, got {self.op!r}")
        want = 3 if self.kind == "box" else 2
        if len(self.size) != want or min(self.size) <= 0.0:
            raise ValueError(f"{self.kind} size must be {want} positive lengths in m, got {self.size}")

    def mesh(self, sections: int = 96) -> trimesh.Trimesh:
        if self.kind == "box":
            m = trimesh.creation.box(extents=self.size)
        else:
            m = trimesh.creation.cylinder(radius=self.size[0], height=self.size[1], sections=sections)
        T = trimesh.transformations.quaternion_matrix(self.quat)
        T[:3, 3] = self.pos
        m.apply_transform(T)
        return m


def csg(primitives: list[Primitive]) -> trimesh.Trimesh:
    """Exact CSG mesh of primitives applied in order (manifold3d): the visual mesh of a part."""
    if not primitives or primitives[0].op != "union":
        raise ValueError("a part's first primitive must be a union (the solid that others cut into)")
    solid = primitives[0].mesh()
    for p in primitives[1:]:
        m = p.mesh()
        solid = solid.union(m, engine="manifold") if p.op == "union" else solid.difference(m, engine="manifold")
    return solid


@dataclass
class Part:
    """A rigid part: its solid, visual mesh and contact samples, all in the part frame (m).

    Attributes:
        name: label used in logs and recordings.
        mesh: watertight visual/collision mesh.
        primitives: analytic description (empty for mesh parts).
        surface_points: (S, 3) evenly spread surface samples.
        edge_points: (E, 3) samples along sharp edges.
        grid_resolution: m, the SDF grid's spacing (mesh parts with ``contact_sdf="grid"``).
        contact_sdf: mesh parts: ``"mesh"`` (exact BVH queries, default) or ``"grid"`` (dense sampled grid).
    """

    name: str
    mesh: trimesh.Trimesh
    primitives: list[Primitive] = field(default_factory=list)
    surface_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    edge_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    grid_resolution: float = 0.0
    contact_sdf: str = "mesh"
    _shapes: dict = field(default_factory=dict, repr=False)  # SdfShape per device, built once
    _meshes: dict = field(default_factory=dict, repr=False)  # wp.Mesh per device: the BVH must outlive the shape

    @staticmethod
    def from_primitives(name: str, primitives: list[Primitive], spacing: float,
                        face_spacing: float | None = None) -> "Part":
        """Build a part from primitives. Samples: sharp edges every ``spacing / 2`` (m), faces every
        ``face_spacing`` (default ``spacing``)."""
        part = Part(name=name, mesh=csg(list(primitives)), primitives=list(primitives))
        part._sample(spacing, face_spacing)
        return part

    @staticmethod
    def from_mesh_file(name: str, path: str, spacing: float, grid_resolution: float, scale: float = 1.0,
                       face_spacing: float | None = None, contact_sdf: str = "mesh") -> "Part":
        """Load an STL/OBJ/PLY mesh (units: m after ``scale``) as a part whose contact queries the mesh
        exactly (``contact_sdf="mesh"``) or a sampled SDF grid of spacing ``grid_resolution`` (``"grid"``)."""
        if contact_sdf not in ("mesh", "grid"):
            raise ValueError(f"contact_sdf must be 'mesh' (exact BVH queries) or 'grid', got {contact_sdf!r}")
        if not os.path.isfile(path):
            raise FileNotFoundError(f"mesh file for part {name!r} not found: {path}")
        try:
            mesh = trimesh.load(path, force="mesh")
        except Exception as exc:  # trimesh raises many types for unreadable files
            raise ValueError(f"cannot read mesh file {path!r} for part {name!r}: {exc}") from exc
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise ValueError(f"mesh file {path!r} holds no triangles")
        mesh.apply_scale(scale)
        if not mesh.is_watertight:
            raise ValueError(
                f"mesh {path!r} is not watertight: inside/outside (the SDF sign) is undefined; repair it first"
            )
        if contact_sdf == "grid" and grid_resolution <= 0.0:
            raise ValueError(f"grid_resolution must be > 0 m, got {grid_resolution}")
        part = Part(name=name, mesh=mesh, grid_resolution=grid_resolution, contact_sdf=contact_sdf)
        part._sample(spacing, face_spacing)
        return part

    # ------------------------------------------------------------------ sampling
    def _sample(self, spacing: float, face_spacing: float | None) -> None:
        face_spacing = spacing if face_spacing is None else face_spacing
        if spacing <= 0.0 or face_spacing <= 0.0:
            raise ValueError(f"sample spacings must be > 0 m, got {spacing} (edges) and {face_spacing} (faces)")
        rng = np.random.default_rng(0)  # geometry is part of the task, not of the run's seed
        count = int(np.ceil(self.mesh.area / face_spacing**2 * 1.3))
        # Poisson-disc rejection always returns fewer than `count` points; trimesh warns about it
        log = logging.getLogger("trimesh")
        level = log.level
        log.setLevel(logging.ERROR)
        try:
            pts, _ = trimesh.sample.sample_surface_even(self.mesh, count, radius=0.8 * face_spacing, seed=rng)
        finally:
            log.setLevel(level)
        self.surface_points = np.asarray(pts, dtype=np.float64)
        self.edge_points = _sample_sharp_edges(self.mesh, 0.5 * spacing)
        if self.primitives:  # snap faceted-cylinder samples onto the analytic surface
            self.surface_points = self._project(self.surface_points)
            self.edge_points = self._project(self.edge_points)

    def _project(self, pts: np.ndarray) -> np.ndarray:
        if len(pts) == 0:
            return pts
        eps = 1e-6
        d = self.sdf(pts)
        grad = np.stack(
            [(self.sdf(pts + e) - self.sdf(pts - e)) / (2 * eps) for e in np.eye(3) * eps], axis=1
        )
        grad /= np.maximum(np.linalg.norm(grad, axis=1, keepdims=True), 1e-12)
        return pts - d[:, None] * grad

    # ------------------------------------------------------------------ device data
    def sdf_shape(self, device: str) -> SdfShape:
        """The part's solid as a Warp ``SdfShape`` on ``device`` (built once per device)."""
        key = str(wp.get_device(device))
        if key not in self._shapes:
            self._shapes[key] = self._build_shape(key)
        return self._shapes[key]

    def _build_shape(self, device: str) -> SdfShape:
        s = SdfShape()
        if self.primitives:
            xf = [
                wp.transform(wp.vec3(*p.pos), wp.quat(p.quat[1], p.quat[2], p.quat[3], p.quat[0]))
                for p in self.primitives
            ]
            params = [
                wp.vec4(p.size[0] / 2, p.size[1] / 2, p.size[2] / 2, 0.0)
                if p.kind == "box"
                else wp.vec4(p.size[0], p.size[1] / 2, 0.0, 0.0)
                for p in self.primitives
            ]
            s.prim_type = wp.array([_KINDS[p.kind] for p in self.primitives], dtype=wp.int32, device=device)
            s.prim_op = wp.array([_OPS[p.op] for p in self.primitives], dtype=wp.int32, device=device)
            s.prim_xform = wp.array(xf, dtype=wp.transform, device=device)
            s.prim_xform_inv = wp.array([wp.transform_inverse(x) for x in xf], dtype=wp.transform, device=device)
            s.prim_aligned = wp.array([int(np.allclose(p.quat, (1.0, 0.0, 0.0, 0.0))) for p in self.primitives],
                                      dtype=wp.int32, device=device)
            s.prim_params = wp.array(params, dtype=wp.vec4, device=device)
            s.count = len(self.primitives)
            s.grid = wp.zeros((2, 2, 2), dtype=wp.float32, device=device)
            s.grid_origin = wp.vec3(0.0)
            s.grid_spacing = 1.0
            s.mesh = 0
            s.grid_error = 0.0
        else:
            s.prim_type = wp.array([3 if self.contact_sdf == "mesh" else 2], dtype=wp.int32, device=device)
            s.prim_op = wp.array([0], dtype=wp.int32, device=device)
            s.prim_xform = wp.array([wp.transform_identity()], dtype=wp.transform, device=device)
            s.prim_xform_inv = wp.array([wp.transform_identity()], dtype=wp.transform, device=device)
            s.prim_aligned = wp.array([1], dtype=wp.int32, device=device)
            s.prim_params = wp.zeros(1, dtype=wp.vec4, device=device)
            s.count = 1
            # both modes sample the grid; with "mesh" it only filters the exact BVH queries, so it may be coarse
            origin, grid, h = self._mesh_grid(device)
            s.grid = grid
            s.grid_origin = wp.vec3(*origin)
            s.grid_spacing = h
            s.mesh = self._warp_mesh(device).id if self.contact_sdf == "mesh" else 0
            s.grid_error = float(np.sqrt(3.0) * h + 1e-6)  # + float32 rounding of the node values
        return s

    def _warp_mesh(self, device: str) -> wp.Mesh:
        """The part's triangle mesh with its BVH on ``device`` (kept alive by the part)."""
        if device not in self._meshes:
            self._meshes[device] = wp.Mesh(
                points=wp.array(self.mesh.vertices, dtype=wp.vec3, device=device),
                indices=wp.array(self.mesh.faces.reshape(-1), dtype=wp.int32, device=device),
            )
        return self._meshes[device]

    def _mesh_grid(self, device: str):
        """``(origin, grid, spacing)``: the SDF sampled every ``grid_resolution`` m around the mesh. As the
        exact queries' filter (``contact_sdf="mesh"``) a grid too large is coarsened until it fits (accuracy
        unchanged, only more queries); as the contact SDF itself (``"grid"``) that is an error."""
        h = self.grid_resolution if self.grid_resolution > 0.0 else float(np.max(self.mesh.extents)) / 64
        while True:
            lo = self.mesh.bounds[0] - GRID_MARGIN * h
            hi = self.mesh.bounds[1] + GRID_MARGIN * h
            n = np.ceil((hi - lo) / h).astype(int) + 1
            if np.prod(n) <= MAX_GRID_CELLS:
                break
            if self.contact_sdf == "grid":
                raise ValueError(f"SDF grid {tuple(n)} for part {self.name!r} too large; raise grid_resolution "
                                 f"or use contact_sdf='mesh' (exact at any size)")
            h *= 1.25
        mesh = self._warp_mesh(device)
        grid = wp.zeros(tuple(int(v) for v in n), dtype=wp.float32, device=device)
        max_dist = float(np.linalg.norm(hi - lo))
        wp.launch(mesh_sdf_grid_kernel, dim=grid.shape, inputs=[mesh.id, wp.vec3(*lo), h, max_dist, grid], device=device)
        return lo, grid, h

    def sdf(self, points: np.ndarray, device: str = "cpu") -> np.ndarray:
        """Signed distance (m) of (N, 3) points in the part frame; negative inside."""
        pts = wp.array(np.asarray(points, dtype=np.float32), dtype=wp.vec3, device=device)
        out = wp.zeros(len(points), dtype=wp.float32, device=device)
        wp.launch(sdf_eval_kernel, dim=len(points), inputs=[self.sdf_shape(device), pts, out], device=device)
        return out.numpy().astype(np.float64)


def _sharp_edge_chains(vertices: np.ndarray, edges: np.ndarray, turn_deg: float) -> list[np.ndarray]:
    """The (E, 2) vertex-index ``edges`` joined into polylines (arrays of vertex indices), in the order of their
    first edge in ``edges``. A chain ends where other than two edges meet or the direction turns by more than
    ``turn_deg`` (a corner); a loop without such a vertex (a faceted circle) is one closed chain, its first
    vertex repeated at the end."""
    neighbours: dict[int, list[tuple[int, int]]] = {}
    for k, (a, b) in enumerate(edges.tolist()):
        neighbours.setdefault(a, []).append((b, k))
        neighbours.setdefault(b, []).append((a, k))
    cos_turn = np.cos(np.radians(turn_deg))

    def is_end(v: int) -> bool:
        if len(neighbours[v]) != 2:
            return True
        (a, _), (b, _) = neighbours[v]
        d1, d2 = vertices[v] - vertices[a], vertices[b] - vertices[v]
        return float(np.dot(d1, d2)) < cos_turn * float(np.linalg.norm(d1) * np.linalg.norm(d2))

    used = np.zeros(len(edges), dtype=bool)

    def walk(v: int, k: int) -> tuple[int, np.ndarray]:
        chain, first = [v], k
        while True:
            used[k] = True
            v = next(u for u, kk in neighbours[v] if kk == k)
            chain.append(v)
            free = [kk for _, kk in neighbours[v] if not used[kk]]
            if is_end(v) or not free:  # a single edge keeps its stored direction
                return first, np.asarray(chain if len(chain) > 2 else edges[first])
            k = free[0]
            first = min(first, k)

    chains = [walk(v, k) for v in neighbours if is_end(v) for _, k in neighbours[v] if not used[k]]
    chains += [walk(int(edges[k, 0]), k) for k in range(len(edges)) if not used[k]]  # the closed loops
    return [chain for _, chain in sorted(chains, key=lambda c: c[0])]


def _sample_sharp_edges(mesh: trimesh.Trimesh, spacing: float, angle_deg: float = 30.0) -> np.ndarray:
    """(E, 3) points every ``spacing`` (m) of arc length along the mesh's convex edges sharper than ``angle_deg``.

    Edges are followed as polylines (corners sharper than ``angle_deg`` end them), so a faceted circle whose
    facets are shorter than ``spacing`` carries one sample per ``spacing``, not one per facet: the contact
    stiffness per metre of rim (``k_p`` per sample) is then the spacing's, whatever the mesh's resolution."""
    # only convex edges: a concave (inside) edge can never poke into the other part, whose own convex
    # features and faces already sample that contact
    sharp = (mesh.face_adjacency_angles > np.radians(angle_deg)) & mesh.face_adjacency_convex
    edges = mesh.face_adjacency_edges[sharp]
    if len(edges) == 0:
        return np.zeros((0, 3))
    out = []
    for chain in _sharp_edge_chains(mesh.vertices, edges, angle_deg):
        poly = mesh.vertices[chain]
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
        n = max(int(np.ceil(arc[-1] / spacing)), 1)
        t = (np.arange(n) + 0.5) / n  # midpoints of n equal pieces: never on a corner
        if len(poly) == 2:  # a straight edge: its points exactly as a per-segment sampler would place them
            out.append(poly[0] + t[:, None] * (poly[1] - poly[0]))
            continue
        at = t * arc[-1]
        seg = np.clip(np.searchsorted(arc, at, side="right") - 1, 0, len(poly) - 2)
        u = (at - arc[seg]) / np.maximum(arc[seg + 1] - arc[seg], 1e-300)
        out.append(poly[seg] + u[:, None] * (poly[seg + 1] - poly[seg]))
    pts = np.concatenate(out)
    # merge near-duplicates (overlapping edges of coplanar triangle splits)
    key = np.round(pts / (0.25 * spacing)).astype(np.int64)
    _, idx = np.unique(key, axis=0, return_index=True)
    return pts[np.sort(idx)]


@dataclass
class SampleClusters:
    """Contact samples sorted into spatial clusters, for the broad phase.

    points: (P, 3) part frame, sorted by cluster; start: (C+1,) offsets; center: (C, 3); radius: (C,).
    """

    points: np.ndarray
    start: np.ndarray
    center: np.ndarray
    radius: np.ndarray


def cluster_points(points: np.ndarray, cell: float) -> SampleClusters:
    """Group (P, 3) points into cubic cells of edge ``cell`` (m)."""
    if len(points) == 0:
        z = np.zeros((0, 3))
        return SampleClusters(z, np.zeros(1, dtype=np.int32), z, np.zeros(0))
    key = np.floor(points / cell).astype(np.int64)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    order = np.argsort(inv, kind="stable")
    pts = points[order]
    inv = inv.reshape(-1)[order]
    counts = np.bincount(inv)
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    center = np.stack([pts[start[i] : start[i + 1]].mean(0) for i in range(len(counts))])
    radius = np.array([np.linalg.norm(pts[start[i] : start[i + 1]] - center[i], axis=1).max() for i in range(len(counts))])
    return SampleClusters(pts, start, center, radius)
