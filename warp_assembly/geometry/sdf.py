"""Signed distance functions of assembly parts, evaluated inside Warp kernels.

A part's solid is a constructive sequence of primitives, each placed by a transform in the part
frame: ``union`` takes ``min(d, d_i)``, ``subtract`` takes ``max(d, -d_i)``. With exact primitive
distances this never overestimates the true distance, which the contact broad phase relies on
(a cluster of sample points whose centre is farther than its radius cannot touch). Arbitrary CAD
parts use exact queries of the triangle mesh's BVH (``PRIM_MESH``: closest point, sign from the
angle-weighted pseudo-normal, so distance, sign and normal are exact for a watertight mesh at any
scale) or, for coarse parts, a sampled distance grid with trilinear interpolation (``PRIM_GRID``).
"""

from __future__ import annotations

import warp as wp

PRIM_BOX = wp.constant(0)
PRIM_CYLINDER = wp.constant(1)
PRIM_GRID = wp.constant(2)
PRIM_MESH = wp.constant(3)

OP_UNION = wp.constant(0)
OP_SUBTRACT = wp.constant(1)

SDF_FAR = wp.constant(1.0e6)
GRID_MARGIN = wp.constant(3)  # cells between a part's bounding box and its grid's border (Part._mesh_grid)


@wp.struct
class SdfShape:
    """One part's solid, in its own frame.

    ``params`` per primitive: box ``(hx, hy, hz, 0)`` half extents; cylinder ``(r, h, 0, 0)`` radius and
    half height along the local z axis; grid and mesh ``(0, 0, 0, 0)`` (the fields below are used).
    ``mesh``: ``wp.Mesh.id`` of the part's triangle mesh (``PRIM_MESH``; 0 otherwise), whose exact queries
    the grid filters; ``grid_error`` (m) bounds the grid's interpolation error, ``sqrt(3) grid_spacing``.
    """

    prim_type: wp.array(dtype=wp.int32)
    prim_op: wp.array(dtype=wp.int32)
    prim_xform: wp.array(dtype=wp.transform)
    prim_xform_inv: wp.array(dtype=wp.transform)
    prim_aligned: wp.array(dtype=wp.int32)
    prim_params: wp.array(dtype=wp.vec4)
    count: wp.int32
    grid: wp.array3d(dtype=wp.float32)
    grid_origin: wp.vec3
    grid_spacing: wp.float32
    mesh: wp.uint64
    grid_error: wp.float32


@wp.func
def sdf_box(p: wp.vec3, h: wp.vec3) -> float:
    q = wp.vec3(wp.abs(p[0]) - h[0], wp.abs(p[1]) - h[1], wp.abs(p[2]) - h[2])
    m = wp.max(q[0], wp.max(q[1], q[2]))
    if m <= 0.0:  # inside (the common case for contact samples): no square root
        return m
    return wp.length(wp.vec3(wp.max(q[0], 0.0), wp.max(q[1], 0.0), wp.max(q[2], 0.0)))


@wp.func
def sdf_cylinder(p: wp.vec3, radius: float, half_height: float) -> float:
    dr = wp.sqrt(p[0] * p[0] + p[1] * p[1]) - radius
    dz = wp.abs(p[2]) - half_height
    # outside the mantle and beyond a cap: the distance to the rim; otherwise the larger excess
    # (sqrt(x^2) = |x| in IEEE arithmetic, so this equals the closed form bit for bit)
    if dr > 0.0 and dz > 0.0:
        return wp.sqrt(dr * dr + dz * dz)
    return wp.max(dr, dz)


@wp.func
def sdf_grid(shape: SdfShape, p: wp.vec3) -> float:
    """Trilinear interpolation of the sampled grid; outside it a lower bound, ``b - e - sqrt(3) h`` with
    ``e`` the distance to the grid box and ``b`` the value at the nearest grid point (1-Lipschitz; ``b + e``
    overestimates whenever the nearest surface point is not straight across, and the broad phase then
    declared touching parts clear: issue 10's tilted pegs fell 1.3 mm into the plate undetected), raised
    to the distance to the solid's bounding box (``GRID_MARGIN`` cells inside the grid's), exact straight across."""
    u = (p - shape.grid_origin) / shape.grid_spacing
    nx = shape.grid.shape[0]
    ny = shape.grid.shape[1]
    nz = shape.grid.shape[2]
    cx = wp.clamp(u[0], 0.0, float(nx - 1) - 1.0e-4)
    cy = wp.clamp(u[1], 0.0, float(ny - 1) - 1.0e-4)
    cz = wp.clamp(u[2], 0.0, float(nz - 1) - 1.0e-4)
    i = int(cx)
    j = int(cy)
    k = int(cz)
    fx = cx - float(i)
    fy = cy - float(j)
    fz = cz - float(k)
    c00 = wp.lerp(shape.grid[i, j, k], shape.grid[i + 1, j, k], fx)
    c10 = wp.lerp(shape.grid[i, j + 1, k], shape.grid[i + 1, j + 1, k], fx)
    c01 = wp.lerp(shape.grid[i, j, k + 1], shape.grid[i + 1, j, k + 1], fx)
    c11 = wp.lerp(shape.grid[i, j + 1, k + 1], shape.grid[i + 1, j + 1, k + 1], fx)
    d = wp.lerp(wp.lerp(c00, c10, fy), wp.lerp(c01, c11, fy), fz)
    outside = wp.length(wp.vec3(u[0] - cx, u[1] - cy, u[2] - cz)) * shape.grid_spacing
    if outside > 0.0:
        # the solid lies GRID_MARGIN cells inside the grid's box: the distance to that inner box is a bound
        m = float(GRID_MARGIN)
        ix = u[0] - wp.clamp(u[0], m, float(nx - 1) - m)
        iy = u[1] - wp.clamp(u[1], m, float(ny - 1) - m)
        iz = u[2] - wp.clamp(u[2], m, float(nz - 1) - m)
        # and the nearest node's value less the way there and the interpolation's error (sqrt(3) cells)
        return wp.max(wp.length(wp.vec3(ix, iy, iz)) * shape.grid_spacing, d - outside - 1.7321 * shape.grid_spacing)
    return d


@wp.func
def sdf_mesh(shape: SdfShape, p: wp.vec3) -> float:
    """Exact signed distance to the watertight mesh within the grid's error band of the surface, a
    positive lower bound beyond it.

    The coarse grid (exact distances at its nodes, 1-Lipschitz) is within ``grid_error = sqrt(3) h`` of
    the true distance everywhere, so a grid value above that proves the point outside and the BVH query
    (about 1 µs, 50x a grid lookup) is spent only on points near or inside the surface, with a search
    radius the grid bounds (``4 grid_error`` covers the exterior extension too)."""
    g = sdf_grid(shape, p)
    if g > shape.grid_error:
        return g - shape.grid_error
    max_dist = wp.abs(g) + 4.0 * shape.grid_error
    q = wp.mesh_query_point_sign_normal(shape.mesh, p, max_dist)
    if not q.result:
        return max_dist
    c = wp.mesh_eval_position(shape.mesh, q.face, q.u, q.v)
    return q.sign * wp.length(p - c)


@wp.func
def sdf_mesh_grad(shape: SdfShape, p: wp.vec3) -> wp.vec3:
    """Outward unit gradient of the mesh SDF: along ``p - closest`` (the exact gradient, also at edges
    and corners, where a face normal would be wrong), the face normal on the surface itself."""
    q = wp.mesh_query_point_sign_normal(shape.mesh, p, wp.abs(sdf_grid(shape, p)) + 4.0 * shape.grid_error)
    if not q.result:
        return wp.vec3(0.0, 0.0, 1.0)
    c = wp.mesh_eval_position(shape.mesh, q.face, q.u, q.v)
    delta = p - c
    dist = wp.length(delta)
    if dist > 1.0e-9:
        return delta * (q.sign / dist)
    return wp.mesh_eval_face_normal(shape.mesh, q.face)


@wp.func
def to_primitive(shape: SdfShape, i: int, p_part: wp.vec3) -> wp.vec3:
    """``p_part`` in primitive ``i``'s frame; axis-aligned primitives (most parts) skip the rotation."""
    Xi = shape.prim_xform_inv[i]
    if shape.prim_aligned[i] != 0:
        return p_part + wp.transform_get_translation(Xi)
    return wp.transform_point(Xi, p_part)


@wp.func
def sdf_primitive(shape: SdfShape, i: int, p_part: wp.vec3) -> float:
    p = to_primitive(shape, i, p_part)
    prm = shape.prim_params[i]
    kind = shape.prim_type[i]
    if kind == PRIM_BOX:
        return sdf_box(p, wp.vec3(prm[0], prm[1], prm[2]))
    if kind == PRIM_CYLINDER:
        return sdf_cylinder(p, prm[0], prm[1])
    if kind == PRIM_MESH:
        return sdf_mesh(shape, p)
    return sdf_grid(shape, p)


@wp.func
def sdf_box_grad(p: wp.vec3, h: wp.vec3) -> wp.vec3:
    q = wp.vec3(wp.abs(p[0]) - h[0], wp.abs(p[1]) - h[1], wp.abs(p[2]) - h[2])
    s = wp.vec3(wp.sign(p[0]), wp.sign(p[1]), wp.sign(p[2]))
    if q[0] > 0.0 or q[1] > 0.0 or q[2] > 0.0:
        g = wp.vec3(wp.max(q[0], 0.0) * s[0], wp.max(q[1], 0.0) * s[1], wp.max(q[2], 0.0) * s[2])
        return wp.normalize(g)
    if q[0] >= q[1] and q[0] >= q[2]:
        return wp.vec3(s[0], 0.0, 0.0)
    if q[1] >= q[2]:
        return wp.vec3(0.0, s[1], 0.0)
    return wp.vec3(0.0, 0.0, s[2])


@wp.func
def sdf_cylinder_grad(p: wp.vec3, radius: float, half_height: float) -> wp.vec3:
    rho = wp.sqrt(p[0] * p[0] + p[1] * p[1])
    radial = wp.vec3(1.0, 0.0, 0.0)
    if rho > 1.0e-12:
        radial = wp.vec3(p[0] / rho, p[1] / rho, 0.0)
    dr = rho - radius
    dz = wp.abs(p[2]) - half_height
    axial = wp.vec3(0.0, 0.0, wp.sign(p[2]))
    if dr > 0.0 and dz > 0.0:
        return wp.normalize(radial * dr + axial * dz)
    if dr > dz:
        return radial
    return axial


@wp.func
def sdf_primitive_grad(shape: SdfShape, i: int, p_part: wp.vec3, eps: float) -> wp.vec3:
    """Outward unit gradient of primitive ``i`` at ``p_part``, in the part frame."""
    X = shape.prim_xform[i]
    p = to_primitive(shape, i, p_part)
    prm = shape.prim_params[i]
    kind = shape.prim_type[i]
    g = wp.vec3(0.0, 0.0, 1.0)
    if kind == PRIM_BOX:
        g = sdf_box_grad(p, wp.vec3(prm[0], prm[1], prm[2]))
    elif kind == PRIM_CYLINDER:
        g = sdf_cylinder_grad(p, prm[0], prm[1])
    elif kind == PRIM_MESH:
        g = sdf_mesh_grad(shape, p)
    else:
        ex = wp.vec3(eps, 0.0, 0.0)
        ey = wp.vec3(0.0, eps, 0.0)
        ez = wp.vec3(0.0, 0.0, eps)
        g = wp.vec3(
            sdf_grid(shape, p + ex) - sdf_grid(shape, p - ex),
            sdf_grid(shape, p + ey) - sdf_grid(shape, p - ey),
            sdf_grid(shape, p + ez) - sdf_grid(shape, p - ez),
        )
        if wp.length(g) < 1.0e-12:
            g = wp.vec3(0.0, 0.0, 1.0)
        g = wp.normalize(g)
    if shape.prim_aligned[i] != 0:
        return g
    return wp.transform_vector(X, g)


ALL_PRIMITIVES = wp.constant(-1)  # a mask with every bit set


@wp.func
def sdf_relevant_mask(shape: SdfShape, c: wp.vec3, radius: float, margin: float) -> int:
    """Bit mask of the primitives that can decide the CSG value of a penetrating point in the ball
    ``|x - c| <= radius``: a union primitive only if it reaches into the ball (SDFs are 1-Lipschitz, so
    ``d_i(c) >= radius`` keeps it positive there and never the minimum of a negative value); a cut only if
    it comes within ``margin`` (the deepest penetration still simulated) of the ball. Zero when no union
    primitive reaches the ball, which makes it the cluster broad phase too."""
    mask = int(0)
    solid = int(0)
    for i in range(shape.count):
        di = sdf_primitive(shape, i, c)
        reach = radius
        if shape.prim_op[i] == OP_SUBTRACT:
            reach = radius + margin
        if di < reach:
            mask = mask | (1 << i)
            if shape.prim_op[i] == OP_UNION:
                solid = 1
    if solid == 0:  # no solid reaches the ball: nothing in it can penetrate, the broad phase skips it
        return 0
    return mask


@wp.func
def sdf_eval_masked(shape: SdfShape, p: wp.vec3, mask: int) -> float:
    """``sdf_eval`` over the primitives whose bit is set in ``mask``."""
    d = SDF_FAR
    for i in range(shape.count):
        if (mask >> i) & 1:
            di = sdf_primitive(shape, i, p)
            if shape.prim_op[i] == OP_UNION:
                d = wp.min(d, di)
            else:
                d = wp.max(d, -di)
    return d


@wp.func
def sdf_eval_owner_masked(shape: SdfShape, p: wp.vec3, mask: int):
    """``sdf_eval_masked`` and the primitive that decides it (its *owner*: the nearest union, or the cut
    that carves the point out), in one pass: ``(d, owner)``."""
    d = SDF_FAR
    owner = int(0)
    for i in range(shape.count):
        if (mask >> i) & 1:
            di = sdf_primitive(shape, i, p)
            if shape.prim_op[i] == OP_UNION:
                if di < d:
                    d = di
                    owner = i
            elif -di > d:
                d = -di
                owner = i
    return d, owner


@wp.func
def sdf_owner_normal(shape: SdfShape, owner: int, p: wp.vec3, eps: float) -> wp.vec3:
    """Outward unit normal at ``p`` of the solid whose value primitive ``owner`` decides: that primitive's
    gradient, flipped for a cut; exact for boxes, cylinders and meshes, central differences on grids."""
    n = sdf_primitive_grad(shape, owner, p, eps)
    if shape.prim_op[owner] == OP_SUBTRACT:
        n = -n
    return n


@wp.func
def sdf_contact_normal_masked(shape: SdfShape, p: wp.vec3, eps: float, mask: int) -> wp.vec3:
    """Outward unit normal at ``p`` (``sdf_owner_normal`` of the deciding primitive among ``mask``'s)."""
    owner = int(0)
    if shape.count > 1:  # a single primitive (mesh and grid parts) owns every point: no extra query
        _d, owner = sdf_eval_owner_masked(shape, p, mask)
    return sdf_owner_normal(shape, owner, p, eps)


@wp.func
def sdf_contact_normal(shape: SdfShape, p: wp.vec3, eps: float) -> wp.vec3:
    """``sdf_contact_normal_masked`` over all primitives."""
    return sdf_contact_normal_masked(shape, p, eps, ALL_PRIMITIVES)


@wp.func
def sdf_eval_normal(shape: SdfShape, p: wp.vec3, eps: float) -> wp.vec4:
    """Signed distance and outward unit normal at ``p``: ``(nx, ny, nz, d)``."""
    n = sdf_contact_normal(shape, p, eps)
    return wp.vec4(n[0], n[1], n[2], sdf_eval(shape, p))


@wp.func
def sdf_eval(shape: SdfShape, p: wp.vec3) -> float:
    """Signed distance of point ``p`` (part frame, m) to the part: negative inside."""
    return sdf_eval_masked(shape, p, ALL_PRIMITIVES)


@wp.kernel
def sdf_eval_kernel(
    # Model:
    shape: SdfShape,
    # Data in:
    points_in: wp.array(dtype=wp.vec3),
    # Data out:
    distance_out: wp.array(dtype=wp.float32),
):
    """Signed distance (m) of each point to the shape."""
    tid = wp.tid()
    distance_out[tid] = sdf_eval(shape, points_in[tid])


@wp.kernel
def mesh_sdf_grid_kernel(
    # Model:
    mesh: wp.uint64,
    origin: wp.vec3,
    spacing: float,
    max_dist: float,
    # Data out:
    grid_out: wp.array3d(dtype=wp.float32),
):
    """Dense signed-distance grid of a closed mesh (winding-number sign), clamped at ``max_dist`` (m)."""
    i, j, k = wp.tid()
    p = origin + wp.vec3(float(i), float(j), float(k)) * spacing
    q = wp.mesh_query_point_sign_winding_number(mesh, p, max_dist)
    if q.result:
        closest = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
        grid_out[i, j, k] = q.sign * wp.length(p - closest)
    else:
        grid_out[i, j, k] = max_dist
