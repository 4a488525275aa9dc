"""The thesis' pose convention inside Warp kernels: the one place where quaternion order is converted.

Thesis (and the public API): ``x = [x, y, z, qw, qx, qy, qz]``; Warp's ``wp.quat`` is ``(x, y, z, w)``.
"""

from __future__ import annotations

import warp as wp

vec7 = wp.types.vector(length=7, dtype=wp.float32)


@wp.func
def transform_to_thesis(X: wp.transform) -> vec7:
    """Warp transform -> ``[x, y, z, qw, qx, qy, qz]``."""
    p = wp.transform_get_translation(X)
    q = wp.transform_get_rotation(X)
    return vec7(p[0], p[1], p[2], q[3], q[0], q[1], q[2])


@wp.func
def thesis_to_transform(x: vec7) -> wp.transform:
    """``[x, y, z, qw, qx, qy, qz]`` -> Warp transform (the quaternion normalised)."""
    return wp.transform(wp.vec3(x[0], x[1], x[2]), wp.normalize(wp.quat(x[4], x[5], x[6], x[3])))


@wp.func
def transform_from_row(x: wp.array2d(dtype=wp.float32), i: int) -> wp.transform:
    """Row ``i`` of a ``(B, 7)`` thesis-order pose array -> Warp transform."""
    return thesis_to_transform(vec7(x[i, 0], x[i, 1], x[i, 2], x[i, 3], x[i, 4], x[i, 5], x[i, 6]))


@wp.func
def twist_from_row(x_dot: wp.array2d(dtype=wp.float32), i: int) -> wp.spatial_vector:
    """Row ``i`` of a ``(B, 6)`` twist array ``[v, omega]`` -> Warp spatial vector."""
    return wp.spatial_vector(x_dot[i, 0], x_dot[i, 1], x_dot[i, 2], x_dot[i, 3], x_dot[i, 4], x_dot[i, 5])
