#!/usr/bin/python3
"""Dining tables drawn too big for their chairs (issue 8, session 33).

Reads the scene JSONs that `cofs generate --out DIR` wrote; over the dining chair / dining
table pairs whose footprints overlap by more than 0.05 m^2 (as `cofs evaluate` counts them),
counts those with the table as the later object, and of these the ones that no longer
overlap with the table 20% smaller in both directions (a table too big for its ring of
chairs, rather than off its centre).

Analysis tooling only (Debian's /usr/bin/python3, standard library): nothing in cofs runs it.
Usage: scripts/experiments/table_chair33.py DIR [DIR...]
"""
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from draw_order import COLLISION_AREA, floor_objects, footprint, overlap  # noqa: E402


def scaled(o, k):
    """`o` with its half sizes times k (same position and yaw)."""
    return dict(o, half_size=[h * k for h in o["half_size"]])


def main(dirs):
    pairs = later_table = fixed_by_shrink80 = 0
    for objs in floor_objects(dirs):
        for ti, t in enumerate(objs):
            if t["class"] != "dining_table":
                continue
            small = footprint(scaled(t, 0.8))
            for ci, c in enumerate(objs):
                if c["class"] != "dining_chair":
                    continue
                if overlap(footprint(t), footprint(c)) <= COLLISION_AREA:
                    continue
                pairs += 1
                if ti > ci:
                    later_table += 1
                    if overlap(small, footprint(c)) <= COLLISION_AREA:
                        fixed_by_shrink80 += 1
    print({"pairs": pairs, "later_table": later_table, "fixed_by_shrink80": fixed_by_shrink80})


if __name__ == "__main__":
    main(sys.argv[1:])
