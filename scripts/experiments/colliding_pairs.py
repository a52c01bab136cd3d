#!/usr/bin/python3
"""Which classes collide in generated rooms, and who was drawn first (issue 8, session 13).

Reads the scene JSONs that `cofs generate --out DIR` wrote; over the pairs of floor objects
whose footprints overlap by more than 0.05 m^2 (as `cofs evaluate` counts them), counts
(larger class, smaller class, whether the larger was drawn later), and prints where each
nightstand that collides with a bed sits in the bed's frame (x / half width, z / half
depth; the bed's front is +z).

Analysis tooling only (Debian's /usr/bin/python3, standard library): nothing in cofs runs it.
Usage: scripts/experiments/colliding_pairs.py DIR [DIR...]
"""
import collections
import math
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from draw_order import COLLISION_AREA, floor_objects, footprint, overlap  # noqa: E402


def area(o):
    return o["half_size"][0] * o["half_size"][2]


def main(dirs):
    pairs, beside_bed = collections.Counter(), []
    for objs in floor_objects(dirs):
        for i in range(len(objs)):
            for j in range(i + 1, len(objs)):
                a, b = objs[i], objs[j]  # a drawn before b
                if overlap(footprint(a), footprint(b)) <= COLLISION_AREA:
                    continue
                big, small = (a, b) if area(a) >= area(b) else (b, a)
                pairs[(big["class"], small["class"], "larger later" if big is b else "larger first")] += 1
                if big["class"].endswith("bed") and small["class"] == "nightstand":
                    dx = small["position"][0] - big["position"][0]
                    dz = small["position"][2] - big["position"][2]
                    c, s = math.cos(big["yaw"]), math.sin(big["yaw"])
                    beside_bed.append(((c * dx - s * dz) / big["half_size"][0],
                                       (s * dx + c * dz) / big["half_size"][2]))
    for (big, small, order), n in pairs.most_common(12):
        print(f"{n:4d}  {big} / {small}, {order}")
    print("nightstands colliding with a bed, in its frame (x / hx, z / hz):")
    print(" ".join(f"({x:.2f}, {z:.2f})" for x, z in sorted(beside_bed)))


if __name__ == "__main__":
    main(sys.argv[1:])
