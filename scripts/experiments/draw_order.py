#!/usr/bin/python3
"""Draw order and collisions of generated rooms (issue 8, session 11).

Reads the scene JSONs that `cofs generate --out DIR` wrote (objects in the order the
sampler drew them) and prints, for the rooms whose first floor object is their largest
footprint and for the others: rooms, rooms with a collision (two floor footprints
overlapping by more than 0.05 m^2, as `cofs evaluate` counts them), and, over the
colliding pairs, how often the larger object was drawn after the smaller one.

Analysis tooling only (Debian's /usr/bin/python3, standard library): nothing in cofs runs it.
Usage: scripts/experiments/draw_order.py DIR [DIR...]
"""
import json
import math
import pathlib
import sys

CEILING = {"ceiling_lamp", "pendant_lamp"}
COLLISION_AREA = 0.05


def footprint(o):
    """The object's footprint corners in (x, z), counter-clockwise (the yaw is a rotation,
    so the local corners' order keeps its orientation)."""
    hx, _, hz = o["half_size"]
    x, _, z = o["position"]
    c, s = math.cos(o["yaw"]), math.sin(o["yaw"])
    return [(x + c * lx + s * lz, z - s * lx + c * lz)
            for lx, lz in ((-hx, -hz), (hx, -hz), (hx, hz), (-hx, hz))]


def area(poly):
    """Signed shoelace area: positive for a counter-clockwise ring."""
    return 0.5 * sum(poly[i - 1][0] * poly[i][1] - poly[i][0] * poly[i - 1][1]
                     for i in range(len(poly)))


def clip(subject, clipper):
    """Sutherland-Hodgman: the part of convex `subject` inside convex `clipper` (CCW)."""
    out = subject
    for i in range(len(clipper)):
        a, b = clipper[i - 1], clipper[i]
        inp, out = out, []
        if not inp:
            break

        def inside(p):
            return (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0

        def cross(p, q):
            dx, dy = q[0] - p[0], q[1] - p[1]
            ex, ey = b[0] - a[0], b[1] - a[1]
            den = dx * ey - dy * ex
            t = ((a[0] - p[0]) * ey - (a[1] - p[1]) * ex) / den
            return (p[0] + t * dx, p[1] + t * dy)

        for j in range(len(inp)):
            p, q = inp[j - 1], inp[j]
            if inside(q):
                if not inside(p):
                    out.append(cross(p, q))
                out.append(q)
            elif inside(p):
                out.append(cross(p, q))
    return out


def overlap(a, b):
    inter = clip(a, b)
    return abs(area(inter)) if len(inter) >= 3 else 0.0


def scenes(dirs):
    """Each cofs-scene JSON under `dirs` (recursively, in name order), parsed; other JSON
    files are skipped."""
    for d in dirs:
        for f in sorted(pathlib.Path(d).rglob("*.json")):
            try:
                scene = json.loads(f.read_text())
            except (OSError, ValueError):
                continue
            if scene.get("format") == "cofs-scene":
                yield scene


def floor_objects(dirs):
    """Per cofs-scene JSON under `dirs` (as `scenes`), its floor objects in draw order."""
    for scene in scenes(dirs):
        yield [o for o in scene["objects"] if o["class"] not in CEILING]


def main(dirs):
    groups = {True: [0, 0, 0, 0], False: [0, 0, 0, 0]}  # rooms, colliding rooms, pairs, larger later
    for objs in floor_objects(dirs):
        if not objs:
            continue
        polys = [footprint(o) for o in objs]
        areas = [abs(area(p)) for p in polys]
        first_largest = areas[0] >= max(areas) - 1e-9
        g = groups[first_largest]
        g[0] += 1
        collided = False
        for i in range(len(objs)):
            for j in range(i + 1, len(objs)):
                if overlap(polys[i], polys[j]) > COLLISION_AREA:
                    collided = True
                    g[2] += 1
                    g[3] += areas[j] > areas[i]  # j was drawn after i
        g[1] += collided
    print("| first floor object | rooms | rooms with a collision | colliding pairs | larger one drawn later |")
    print("|---|---|---|---|---|")
    for key, name in ((True, "the largest"), (False, "not the largest")):
        r, c, p, later = groups[key]
        print(f"| {name} | {r} | {100.0 * c / max(r, 1):.1f}% | {p} | "
              f"{100.0 * later / max(p, 1):.1f}% |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
