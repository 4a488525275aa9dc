"""Generate the shipped CAD example for the ``mesh_pair`` task: a keyed shaft into a hub.

The STL files next to this module are its output (``python -m warp_assembly.assets.make_meshes``);
they stand in for any CAD pair given by path.
"""

from __future__ import annotations

import os

from warp_assembly.geometry.parts import Primitive, csg

HERE = os.path.dirname(os.path.abspath(__file__))


def keyed_pair(clearance: float = 3e-4):
    """(hub, shaft) trimesh meshes in m, each in its own frame; assembled when the frames coincide."""
    mm = 1e-3
    hub = csg([
        Primitive("cylinder", (12 * mm, 16 * mm), (0, 0, -8 * mm)),
        Primitive("cylinder", (5 * mm + clearance / 2, 14 * mm), (0, 0, -5 * mm), op="subtract"),
        Primitive("box", (3 * mm + clearance, 4 * mm, 14 * mm), (0, 5 * mm, -5 * mm), op="subtract"),
    ])
    shaft = csg([
        Primitive("cylinder", (5 * mm, 30 * mm), (0, 0, 3 * mm)),
        Primitive("box", (3 * mm, 2.5 * mm, 12 * mm), (0, 5.5 * mm, -6 * mm)),
    ])
    return hub, shaft


def main() -> None:
    hub, shaft = keyed_pair()
    hub.export(os.path.join(HERE, "keyed_hub.stl"))
    shaft.export(os.path.join(HERE, "keyed_shaft.stl"))


if __name__ == "__main__":
    main()
