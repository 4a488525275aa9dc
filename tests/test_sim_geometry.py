"""Geometry oracles: analytic SDFs vs trimesh, mesh-grid SDF vs the analytic one, cluster masks, samples."""

import numpy as np
import pytest
import trimesh
import warp as wp

from warp_assembly.geometry.parts import Part, Primitive, _sample_sharp_edges, cluster_points
from warp_assembly.geometry.sdf import (
    SdfShape,
    sdf_box,
    sdf_contact_normal_masked,
    sdf_cylinder,
    sdf_eval,
    sdf_eval_masked,
    sdf_eval_owner_masked,
    sdf_owner_normal,
    sdf_relevant_mask,
)
from warp_assembly.sim.kernels import cpu_flags_with_inlining
from warp_assembly.tasks.library import make_task


@wp.kernel
def _primitive_kernel(points: wp.array(dtype=wp.vec3), box_out: wp.array(dtype=float), cyl_out: wp.array(dtype=float)):
    t = wp.tid()
    box_out[t] = sdf_box(points[t], wp.vec3(0.02, 0.01, 0.005))
    cyl_out[t] = sdf_cylinder(points[t], 0.004, 0.01)


def test_box_and_cylinder_distances_match_their_closed_forms():
    # every region: inside (the distance to the nearest face), beside a face, beyond an edge or a rim corner
    rng = np.random.default_rng(11)
    pts = rng.uniform(-0.03, 0.03, size=(20000, 3))
    pts[:5000] *= 0.2  # many inside both
    box, cyl = wp.zeros(len(pts), dtype=float), wp.zeros(len(pts), dtype=float)
    wp.launch(_primitive_kernel, dim=len(pts), inputs=[wp.array(pts, dtype=wp.vec3), box, cyl])
    q = np.abs(pts) - [0.02, 0.01, 0.005]
    box_ref = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0)
    dr, dz = np.hypot(pts[:, 0], pts[:, 1]) - 0.004, np.abs(pts[:, 2]) - 0.01
    cyl_ref = np.hypot(np.maximum(dr, 0), np.maximum(dz, 0)) + np.minimum(np.maximum(dr, dz), 0)
    for got, ref in ((box.numpy(), box_ref), (cyl.numpy(), cyl_ref)):
        assert (ref < 0).sum() > 1000 and (ref > 0).sum() > 10000
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-8)


def test_cpu_flags_raise_inlining_and_keep_the_rest():
    flags = cpu_flags_with_inlining("-march=native -mllvm=-inline-threshold=9000"
                                    " -mllvm -inline-cold-callsite-threshold=3 -mllvm=-slp-recursion-max-depth=4")
    assert flags.split() == ["-march=native", "-mllvm=-slp-recursion-max-depth=4", "-mllvm=-inline-threshold=50000",
                             "-mllvm=-inline-cold-callsite-threshold=20000"]
    assert cpu_flags_with_inlining(None).startswith("-march=native ")


@pytest.fixture(scope="module")
def plate():
    return Part.from_primitives("plate", [
        Primitive("box", (0.04, 0.03, 0.02), (0.0, 0.0, -0.01)),
        Primitive("cylinder", (0.005, 0.03), (0.004, 0.0, -0.01), op="subtract"),
        Primitive("box", (0.01, 0.01, 0.01), (0.0, 0.0, 0.005), (0.92388, 0.0, 0.0, 0.38268)),
    ], spacing=0.002)


def test_analytic_sdf_sign_matches_trimesh_containment(plate):
    rng = np.random.default_rng(0)
    pts = rng.uniform(plate.mesh.bounds[0] - 0.005, plate.mesh.bounds[1] + 0.005, size=(4000, 3))
    d = plate.sdf(pts)
    inside = plate.mesh.contains(pts)
    sure = np.abs(d) > 2e-4  # the CSG mesh's cylinder is faceted
    assert (inside[sure] == (d[sure] < 0)).all()


def test_analytic_sdf_distance_matches_mesh_distance_outside(plate):
    rng = np.random.default_rng(1)
    pts = rng.uniform(plate.mesh.bounds[0] - 0.01, plate.mesh.bounds[1] + 0.01, size=(400, 3))
    d = plate.sdf(pts)
    outside = d > 1e-3
    _, dist, _ = trimesh.proximity.closest_point(plate.mesh, pts[outside])
    # CSG distances are exact outside unions and a lower bound where a cut decides: never larger
    assert (d[outside] <= dist + 1e-4).all()
    assert np.median(np.abs(d[outside] - dist)) < 1e-4


def test_mesh_grid_sdf_agrees_with_analytic(tmp_path):
    peg = make_task("peg_in_hole", size=None, peg_width=0.008, clearance=1e-4)
    path = tmp_path / "plate.stl"
    peg.passive.mesh.export(path)
    grid = Part.from_mesh_file("plate", str(path), spacing=0.002, grid_resolution=3e-4, contact_sdf="grid")
    rng = np.random.default_rng(2)
    # inside the grid's box (the plate's top is at z = 5 mm): outside it the grid gives a bound, tested below
    pts = rng.uniform([-0.012, -0.012, -0.02], [0.012, 0.012, 0.0055], size=(2000, 3))
    near = np.abs(peg.passive.sdf(pts)) < 0.004
    err = np.abs(grid.sdf(pts[near]) - peg.passive.sdf(pts[near]))
    assert np.percentile(err, 95) < 1e-4


def test_grid_sdf_outside_its_box_is_a_lower_bound(tmp_path):
    # issue 10's defect: "distance to the grid box + border value" overestimated beside the box, and the
    # broad phase culled a tilted peg touching the plate; the true distance must never be exceeded
    peg = make_task("peg_in_hole", size=None, peg_width=0.008, clearance=1e-4)
    path = tmp_path / "plate.stl"
    peg.passive.mesh.export(path)
    grid = Part.from_mesh_file("plate", str(path), spacing=0.002, grid_resolution=5e-4, contact_sdf="grid")
    rng = np.random.default_rng(4)
    pts = rng.uniform([-0.03, -0.03, 0.0066], [0.03, 0.03, 0.03], size=(2000, 3))  # above the grid box (z <= 6.5 mm)
    _, true, _ = trimesh.proximity.closest_point(peg.passive.mesh, pts)  # exact (the analytic CSG is a bound too)
    assert (grid.sdf(pts) <= true + 1e-6).all()


@pytest.mark.parametrize("resolution", [5e-4, 2.5e-4])
def test_mesh_sdf_is_exact_near_the_surface_and_a_lower_bound_beyond(tmp_path, resolution):
    peg = make_task("peg_in_hole", size=None, peg_width=0.008, clearance=1e-4, shape="square")
    path = tmp_path / "plate.stl"
    peg.passive.mesh.export(path)
    # 2.5e-4 m failed as a dense grid ("too large"): exact queries have no size limit
    part = Part.from_mesh_file("plate", str(path), spacing=0.002, grid_resolution=resolution)
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.025, -0.025, -0.03], [0.025, 0.025, 0.02], size=(3000, 3))
    # and points hugging the hole's walls, rim edges and corners, where grids are wrong
    surf, _ = trimesh.sample.sample_surface(peg.passive.mesh, 3000, seed=5)
    pts = np.concatenate([pts, surf + rng.normal(0.0, 2e-4, surf.shape)])
    d = part.sdf(pts)
    # the reference: inside, the analytic CSG (exact there for a box minus a box); outside, the mesh's exact
    # closest-point distance (the CSG is only a bound outside, next to the cut)
    true = peg.passive.sdf(pts)
    outside = true > 0.0
    true[outside] = trimesh.proximity.closest_point(peg.passive.mesh, pts[outside])[1]
    band = np.abs(true) < 5e-4
    assert band.sum() > 1000
    assert np.abs(d[band] - true[band]).max() < 2e-6
    assert (d <= true + 2e-6).all() and (d[true > 0] > 0).all()


@wp.kernel
def _masked_kernel(shape: SdfShape, centers: wp.array(dtype=wp.vec3), radius: float, margin: float,
                   points: wp.array2d(dtype=wp.vec3), full: wp.array2d(dtype=float), masked: wp.array2d(dtype=float)):
    c, j = wp.tid()
    mask = sdf_relevant_mask(shape, centers[c], radius, margin)
    full[c, j] = sdf_eval(shape, points[c, j])
    masked[c, j] = sdf_eval_masked(shape, points[c, j], mask)


def test_cluster_masks_keep_every_penetration(plate):
    rng = np.random.default_rng(3)
    C, P, radius, margin = 300, 32, 0.003, 0.002
    centers = rng.uniform(plate.mesh.bounds[0], plate.mesh.bounds[1], size=(C, 3))
    dirs = rng.normal(size=(C, P, 3))
    dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
    pts = centers[:, None] + dirs * radius * rng.uniform(0, 1, size=(C, P, 1)) ** (1 / 3)
    full = wp.zeros((C, P), dtype=float)
    masked = wp.zeros((C, P), dtype=float)
    wp.launch(_masked_kernel, dim=(C, P), inputs=[plate.sdf_shape("cpu"), wp.array(centers, dtype=wp.vec3), radius, margin,
                                                 wp.array(pts, dtype=wp.vec3), full, masked])
    f, m = full.numpy(), masked.numpy()
    relevant = (f < 0) & (f > -margin)
    assert relevant.sum() > 500
    assert np.array_equal(f[relevant], m[relevant])
    assert ((m < 0) == (f < 0))[f > -margin].all()


@wp.kernel
def _owner_kernel(shape: SdfShape, points: wp.array(dtype=wp.vec3), mask: int, value: wp.array(dtype=float),
                  fused: wp.array(dtype=float), normal: wp.array(dtype=wp.vec3), fused_normal: wp.array(dtype=wp.vec3)):
    t = wp.tid()
    value[t] = sdf_eval_masked(shape, points[t], mask)
    normal[t] = sdf_contact_normal_masked(shape, points[t], 1e-5, mask)
    d, owner = sdf_eval_owner_masked(shape, points[t], mask)
    fused[t] = d
    fused_normal[t] = sdf_owner_normal(shape, owner, points[t], 1e-5)


def test_fused_value_and_owner_equal_the_separate_queries(plate):
    # the frame kernel takes a sample's value and its deciding primitive from one pass: the same numbers
    pts = np.random.default_rng(4).uniform(plate.mesh.bounds[0] - 0.005, plate.mesh.bounds[1] + 0.005, size=(5000, 3))
    out = [wp.zeros(len(pts), dtype=t) for t in (float, float, wp.vec3, wp.vec3)]
    for mask in (-1, 0b011, 0b101):
        wp.launch(_owner_kernel, dim=len(pts),
                  inputs=[plate.sdf_shape("cpu"), wp.array(pts, dtype=wp.vec3), mask, *out])
        value, fused, normal, fused_normal = (a.numpy() for a in out)
        assert np.array_equal(value, fused) and np.array_equal(normal, fused_normal)
        assert (value < 0).sum() > 500


def test_samples_lie_on_the_surface_and_edges_on_sharp_features(plate):
    assert np.abs(plate.sdf(plate.surface_points)).max() < 1e-6
    assert np.abs(plate.sdf(plate.edge_points)).max() < 1e-6
    # the hole's rim (r = 5 mm around x = 4 mm at the plate's top) is sampled as an edge
    rim = plate.edge_points[np.isclose(plate.edge_points[:, 2], 0.0, atol=1e-6)]
    r = np.linalg.norm(rim[:, :2] - [0.004, 0.0], axis=1)
    assert (np.abs(r - 0.005) < 1e-5).sum() > 10


def test_clusters_partition_and_bound_their_points():
    pts = np.random.default_rng(4).uniform(-0.02, 0.02, size=(500, 3))
    cl = cluster_points(pts, 0.01)
    assert cl.start[-1] == len(pts) and len(cl.center) == len(cl.start) - 1
    assert np.array_equal(np.sort(cl.points, axis=0), np.sort(pts, axis=0))
    for c in range(len(cl.center)):
        block = cl.points[cl.start[c]:cl.start[c + 1]]
        assert np.linalg.norm(block - cl.center[c], axis=1).max() <= cl.radius[c] + 1e-12


@pytest.mark.parametrize("sections", [96, 24])
def test_round_rims_are_sampled_by_arc_length_not_per_facet(sections):
    """A cylinder's two rims carry one sample per ``spacing`` of arc, evenly, whatever the facet length: the
    96-section rim's facets (0.26 mm) are shorter than the spacing, the 24-section one's (1.05 mm) longer."""
    radius, spacing = 0.004, 5e-4
    mesh = trimesh.creation.cylinder(radius=radius, height=0.02, sections=sections)
    pts = _sample_sharp_edges(mesh, spacing)
    perimeter = 2 * sections * radius * np.sin(np.pi / sections)
    n = int(np.ceil(perimeter / spacing))
    assert len(pts) == 2 * n
    for z in (-0.01, 0.01):
        rim = pts[np.isclose(pts[:, 2], z)]
        assert len(rim) == n
        ang = np.sort(np.arctan2(rim[:, 1], rim[:, 0]))
        gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi])) * radius
        assert np.allclose(gaps, perimeter / n, rtol=0.05)  # even along the arc (chords bend at the facets)


def test_straight_edges_keep_their_corners_apart():
    """A box: every edge is its own chain (corners of 90 deg end them): ceil(L / spacing) midpoints per edge,
    none on a corner."""
    mesh = trimesh.creation.box(extents=(0.01, 0.004, 0.0025))
    spacing = 0.001
    pts = _sample_sharp_edges(mesh, spacing)
    assert len(pts) == 4 * (10 + 4 + 3)
    corners = np.abs(np.abs(pts) - np.array([0.005, 0.002, 0.00125])).max(axis=1)
    assert corners.min() > 0.4 * spacing
