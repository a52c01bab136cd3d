#!/usr/bin/python3
"""How deep the collisions of generated rooms go, and whether sizes explain them (issue 8,
session 12).

Reads the scene JSONs that `cofs generate --out DIR` wrote and, over the pairs of floor
objects whose footprints overlap by more than 0.05 m^2 (as `cofs evaluate` counts them),
prints the penetration (the smaller of the two overlaps of their bounding boxes along x
and z) in metres and as a share of the smaller object's narrower side, and how many pairs
stop colliding when both objects are shrunk, at their drawn centres and yaws, to at most
their class's median size (or 10th percentile) among the rooms read. Few resolved pairs
mean the positions, not the sizes, make the collisions.

Analysis tooling only (Debian's /usr/bin/python3, standard library): nothing in cofs runs it.
Usage: scripts/experiments/penetration.py DIR [DIR...]
"""
import math
import pathlib
import statistics
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from draw_order import COLLISION_AREA, floor_objects, footprint, overlap  # noqa: E402


def extent(o):
    """Half extents of the object's footprint's bounding box along x and z."""
    hx, _, hz = o["half_size"]
    c, s = abs(math.cos(o["yaw"])), abs(math.sin(o["yaw"]))
    return c * hx + s * hz, s * hx + c * hz


def box_overlaps(a, b):
    ea, eb = extent(a), extent(b)
    (ax, _, az), (bx, _, bz) = a["position"], b["position"]
    dx = min(ax + ea[0], bx + eb[0]) - max(ax - ea[0], bx - eb[0])
    dz = min(az + ea[1], bz + eb[1]) - max(az - ea[1], bz - eb[1])
    return dx, dz


def shrunk(o, cap):
    return dict(o, half_size=[min(h, c) for h, c in zip(o["half_size"], cap)])


def main(dirs):
    rooms = list(floor_objects(dirs))
    sizes = {}
    for objs in rooms:
        for o in objs:
            sizes.setdefault(o["class"], []).append(o["half_size"])
    caps = {}
    for name, q in (("median", 0.5), ("10th percentile", 0.1)):
        caps[name] = {c: [sorted(h[i] for h in v)[int(q * (len(v) - 1))] for i in range(3)]
                      for c, v in sizes.items()}
    pen, share, resolved = [], [], {name: 0 for name in caps}
    for objs in rooms:
        for i in range(len(objs)):
            for j in range(i + 1, len(objs)):
                a, b = objs[i], objs[j]
                if overlap(footprint(a), footprint(b)) <= COLLISION_AREA:
                    continue
                dx, dz = box_overlaps(a, b)
                p = max(min(dx, dz), 0.0)
                small = min((a, b), key=lambda o: extent(o)[0] * extent(o)[1])
                pen.append(p)
                share.append(p / (2 * min(extent(small))))
                for name, cap in caps.items():
                    sa, sb = shrunk(a, cap[a["class"]]), shrunk(b, cap[b["class"]])
                    resolved[name] += overlap(footprint(sa), footprint(sb)) <= COLLISION_AREA
    if not pen:
        sys.exit("no colliding pairs")
    quart = lambda v: " / ".join(f"{x:.2f}" for x in statistics.quantiles(v, n=4))
    print(f"rooms {len(rooms)}, colliding pairs {len(pen)}")
    print(f"penetration, quartiles: {quart(pen)} m; share of the smaller object's narrower side: "
          f"{quart(share)}")
    for name, n in resolved.items():
        print(f"pairs resolved with both shrunk to at most the class {name}: {n} "
              f"({100.0 * n / len(pen):.0f}%)")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
