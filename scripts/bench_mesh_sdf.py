"""Benchmark: a sparse narrow-band SDF in ``wp.Volume`` (NanoVDB) against exact BVH queries, keyed hub mesh.

    nice -n 5 python scripts/bench_mesh_sdf.py [--voxel 2.5e-5] [--band-voxels 4] [--points 1000000]
                                              [--repeats 7] [--build-repeats 3]

Issue 10 asks whether the mesh pair's exact contact (``wp.mesh_query_point_sign_normal`` on the hub's BVH,
filtered by a coarse dense grid: ``sdf_mesh``) should become a narrow-band ``wp.Volume`` at voxel size
<= clearance / 4. This builds that volume on the CPU for the passive part of ``configs/task/mesh_pair.yaml``:
8^3-voxel tiles whose centre lies within ``band + sqrt(3) voxel + tile half-diagonal`` of the surface (so every
point with ``|d| <= band`` interpolates active voxels only), each voxel holding the exact signed distance from the
BVH. On the same points (uniform on the hub surface, offset along the face normal by U(-band, band), kept where
the exact ``|d| <= band``) it measures, in one run:
  * accuracy of trilinear ``wp.volume_sample_f`` against the exact BVH distance (max / median / p99 abs error,
    sign errors: all, and those with ``|d| >`` 1 µm);
  * query throughput, single CPU thread (Warp runs a CPU launch on one thread): the volume sample, the BVH query
    with ``max_dist = band + voxel``, and the simulator's own path (``sdf_eval`` of the part's ``SdfShape``: grid filter +
    BVH with the grid's search radius); medians of ``--repeats`` interleaved launches, on the points in random
    order (cache-cold, the worst case) and sorted by tile (coherent, as one world's neighbouring samples);
  * build time (median of ``--build-repeats``) and the NanoVDB buffer's size.
Prints a table; the last line is one JSON object (``ratio_volume_vs_bvh``: volume queries/s over BVH queries/s).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import trimesh
import warp as wp
from omegaconf import OmegaConf

from assembly_common.warp_runtime import init_warp
from warp_assembly.geometry.sdf import sdf_eval_kernel
from warp_assembly.tasks.library import make_task

TILE = 8  # voxels per NanoVDB leaf edge


@wp.func
def exact_distance(mesh: wp.uint64, p: wp.vec3, max_dist: float) -> float:
    q = wp.mesh_query_point_sign_normal(mesh, p, max_dist)
    if not q.result:
        return max_dist
    return q.sign * wp.length(p - wp.mesh_eval_position(mesh, q.face, q.u, q.v))


@wp.kernel
def bvh_kernel(mesh: wp.uint64, max_dist: float, pts: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    t = wp.tid()
    out[t] = exact_distance(mesh, pts[t], max_dist)


@wp.kernel
def volume_kernel(volume: wp.uint64, pts: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    t = wp.tid()
    out[t] = wp.volume_sample_f(volume, wp.volume_world_to_index(volume, pts[t]), wp.Volume.LINEAR)


@wp.kernel
def near_kernel(mesh: wp.uint64, origin: wp.vec3, step: float, reach: float, out: wp.array3d(dtype=wp.int32)):
    """1 where the tile centre ``origin + (i, j, k) step`` lies within ``reach`` of the surface."""
    i, j, k = wp.tid()
    q = wp.mesh_query_point_no_sign(mesh, origin + wp.vec3(float(i), float(j), float(k)) * step, reach)
    out[i, j, k] = wp.where(q.result, 1, 0)


@wp.kernel
def fill_kernel(volume: wp.uint64, mesh: wp.uint64, max_dist: float, tiles: wp.array(dtype=wp.vec3i)):
    t, i, j, k = wp.tid()
    c = tiles[t] + wp.vec3i(i, j, k)
    p = wp.volume_index_to_world(volume, wp.vec3(float(c[0]), float(c[1]), float(c[2])))
    wp.volume_store_f(volume, c[0], c[1], c[2], exact_distance(mesh, p, max_dist))


def build_volume(mesh: wp.Mesh, lo: np.ndarray, hi: np.ndarray, voxel: float, band: float, device: str) -> wp.Volume:
    """Narrow-band SDF: active tiles near the surface, exact BVH distances at their voxels (background +band)."""
    step = TILE * voxel
    half_diag = np.sqrt(3.0) * 0.5 * (TILE - 1) * voxel
    reach = band + np.sqrt(3.0) * voxel + half_diag
    origin = lo - reach
    n = tuple(int(v) for v in np.ceil((hi - lo + 2 * reach) / step) + 1)
    centre = origin + 0.5 * (TILE - 1) * voxel
    near = wp.zeros(n, dtype=wp.int32, device=device)
    wp.launch(near_kernel, dim=n, inputs=[mesh.id, wp.vec3(*centre), step, reach, near], device=device)
    tiles = (np.argwhere(near.numpy() > 0) * TILE).astype(np.int32)
    volume = wp.Volume.allocate_by_tiles(wp.array(tiles, dtype=wp.vec3i, device=device), voxel_size=voxel,
                                         bg_value=band, translation=tuple(origin), device=device)
    active = volume.get_tiles(wp.empty(volume.get_tile_count(), dtype=wp.vec3i, device=device))
    # every voxel of an active tile is within reach + half_diag of the surface: the query always hits
    wp.launch(fill_kernel, dim=(active.shape[0], TILE, TILE, TILE),
              inputs=[volume.id, mesh.id, float(reach + 2 * half_diag), active], device=device)
    return volume


def near_surface_points(hub: trimesh.Trimesh, count: int, band: float, seed: int) -> np.ndarray:
    pts, faces = trimesh.sample.sample_surface(hub, count, seed=seed)
    offset = np.random.default_rng(seed).uniform(-band, band, size=(count, 1))
    return (pts + offset * hub.face_normals[faces]).astype(np.float32)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="configs/task/mesh_pair.yaml")
    ap.add_argument("--voxel", type=float, default=2.5e-5, help="voxel size (m): clearance / 4 at 0.1 mm")
    ap.add_argument("--band-voxels", type=float, default=4.0, help="half-width of the band, in voxels")
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--build-repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default="cpu", help='Warp device, e.g. "cuda:0" (timings above are one CPU thread)')
    args = ap.parse_args()
    init_warp()
    dev = args.device

    cfg = OmegaConf.load(args.task)
    part = make_task(cfg.name, **OmegaConf.to_container(cfg.kwargs, resolve=True)).passive
    hub, band = part.mesh, args.band_voxels * args.voxel
    mesh = wp.Mesh(points=wp.array(hub.vertices, dtype=wp.vec3, device=dev),
                   indices=wp.array(hub.faces.reshape(-1), dtype=wp.int32, device=dev))
    lo, hi = hub.bounds

    build_volume(mesh, lo, hi, 8 * args.voxel, 8 * band, dev)  # warm-up (kernel load), coarse
    volume, build_s = None, []
    for _ in range(args.build_repeats):
        del volume
        t0 = time.perf_counter()
        volume = build_volume(mesh, lo, hi, args.voxel, band, dev)
        wp.synchronize_device(dev)
        build_s.append(time.perf_counter() - t0)

    raw = wp.array(near_surface_points(hub, args.points, band, args.seed), dtype=wp.vec3, device=dev)
    exact = wp.empty(args.points, dtype=float, device=dev)
    wp.launch(bvh_kernel, dim=args.points, inputs=[mesh.id, 2 * band, raw, exact], device=dev)
    keep = np.abs(exact.numpy()) <= band
    shuffled, d_exact = raw.numpy()[keep], exact.numpy()[keep].astype(np.float64)
    n = len(d_exact)
    # the same points in tile order: coherent access, as one world's neighbouring samples in the simulator
    key = np.floor((shuffled - lo) / (TILE * args.voxel)).astype(np.int64)
    pts = {"random": shuffled, "tiled": shuffled[np.lexsort((key[:, 0], key[:, 1], key[:, 2]))]}
    pts = {o: wp.array(v, dtype=wp.vec3, device=dev) for o, v in pts.items()}

    shape = part.sdf_shape(dev)
    launch = {
        "volume": lambda p, o: wp.launch(volume_kernel, dim=n, inputs=[volume.id, p, o], device=dev),
        "bvh": lambda p, o: wp.launch(bvh_kernel, dim=n, inputs=[mesh.id, band + args.voxel, p, o], device=dev),
        "sim": lambda p, o: wp.launch(sdf_eval_kernel, dim=n, inputs=[shape, p, o], device=dev),
    }
    out = {(k, o): wp.empty(n, dtype=float, device=dev) for k in launch for o in pts}
    times: dict[tuple[str, str], list[float]] = {ko: [] for ko in out}
    for r in range(args.repeats + 1):  # interleaved, so a neighbour's load affects all alike; round 0 warms up
        for (k, o), dist in out.items():
            t0 = time.perf_counter()
            launch[k](pts[o], dist)
            wp.synchronize_device(dev)  # a CUDA launch returns before it has run
            times[k, o] += [time.perf_counter() - t0] if r else []
    rate = {ko: n / statistics.median(v) for ko, v in times.items()}

    err = {k: out[k, "random"].numpy().astype(np.float64) - d_exact for k in launch}
    sign_flip = np.sign(out["volume", "random"].numpy()) != np.sign(d_exact)
    dense_cells = float(np.prod(np.ceil((hi - lo) / args.voxel) + 1))
    res = {
        "voxel_m": args.voxel, "band_m": band, "points": n, "mesh_faces": len(hub.faces),
        "vol_abs_err_max_m": float(np.abs(err["volume"]).max()),
        "vol_abs_err_median_m": float(np.median(np.abs(err["volume"]))),
        "vol_abs_err_p99_m": float(np.quantile(np.abs(err["volume"]), 0.99)),
        "vol_sign_errors": int(sign_flip.sum()),
        "vol_sign_errors_beyond_1um": int((sign_flip & (np.abs(d_exact) > 1e-6)).sum()),
        "bvh_abs_err_max_m": float(np.abs(err["bvh"]).max()), "sim_abs_err_max_m": float(np.abs(err["sim"]).max()),
        **{f"{k}_queries_per_s_{o}": v for (k, o), v in rate.items()},
        "ratio_volume_vs_bvh": rate["volume", "random"] / rate["bvh", "random"],
        "ratio_volume_vs_bvh_tiled": rate["volume", "tiled"] / rate["bvh", "tiled"],
        "ratio_volume_vs_sim": rate["volume", "random"] / rate["sim", "random"],
        "ratio_volume_vs_sim_tiled": rate["volume", "tiled"] / rate["sim", "tiled"],
        "build_s_median": statistics.median(build_s), "build_s_all": build_s,
        "volume_bytes": int(volume.array().size), "tiles": int(volume.get_tile_count()),
        "voxels": int(volume.get_voxel_count()), "dense_grid_bytes_same_voxel": 4.0 * dense_cells,
    }
    print(f"keyed hub ({res['mesh_faces']} faces), voxel {args.voxel * 1e6:.1f} µm, band ±{band * 1e6:.0f} µm, "
          f"{n} points with |d| <= band, CPU, 1 thread")
    print(f"{'method':<32}{'q/s random':>12}{'q/s tiled':>12}{'max|err| µm':>13}{'median µm':>11}{'p99 µm':>9}")
    for k, label in (("volume", "wp.Volume trilinear"), ("bvh", "BVH sign_normal, max_dist=band+h"),
                     ("sim", "simulator sdf_eval (grid+BVH)")):
        e = np.abs(err[k])
        print(f"{label:<32}{rate[k, 'random']:>12.3g}{rate[k, 'tiled']:>12.3g}{e.max() * 1e6:>13.3f}"
              f"{np.median(e) * 1e6:>11.3f}{np.quantile(e, 0.99) * 1e6:>9.3f}")
    print(f"volume: {res['tiles']} tiles, {res['voxels']} voxels, {res['volume_bytes'] / 2**20:.1f} MiB "
          f"(dense grid at that voxel: {res['dense_grid_bytes_same_voxel'] / 2**30:.2f} GiB), build "
          f"{res['build_s_median']:.2f} s; sign errors {res['vol_sign_errors']} ({res['vol_sign_errors_beyond_1um']} "
          f"beyond 1 µm); volume/BVH {res['ratio_volume_vs_bvh']:.2f}x random, {res['ratio_volume_vs_bvh_tiled']:.2f}x tiled")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
