#!/usr/bin/python3
"""Why wall-standing objects fail the orientation metric (issue 8, session 39).

Reads the scene JSONs under the given folders (a sharded `cofs evaluate --shard I/N` keeps its
layouts in `<out>/layouts/`; `cofs generate --out DIR` writes them too) and, for every object of
a wall-standing class, measures the gaps from its footprint to the floor's boundary along its
back, front and two sides (rays from the centre, as `back_faces_nearest_wall` in
src/layout/geometry.cpp does, with its 0.05 m tolerance). An object fails when its back is not
the nearest; the failures are split into kinds: the front nearest (turned 180 degrees), in a
corner (back within 0.3 m, a side nearer), a side at a wall with the back away, away from every
wall. Prints the kinds, the failures per class and a seeded sample of (class, back, side, front)
gaps in metres. Usage: orient_failures.py DIR... [--classes a,b,c]
"""
import collections
import math
import pathlib
import random
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from draw_order import scenes  # noqa: E402

# The bedroom's wall-standing classes (the report's by_class rows with a "wall" count) and
# the other room types' wall furniture; --classes replaces them.
WALL = {'wardrobe', 'double_bed', 'single_bed', 'kids_bed', 'tv_stand', 'cabinet', 'shelf',
        'dressing_table', 'bookshelf', 'children_cabinet', 'wine_cabinet', 'console_table',
        'sideboard'}
TOL = 0.05  # back_faces_nearest_wall's tolerance (m)


def ray(poly, c, d):
    """Distance from c along unit d to the first edge of polygon poly (inf when none)."""
    best = math.inf
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        ex, ez = b[0] - a[0], b[1] - a[1]
        den = d[0] * ez - d[1] * ex
        if abs(den) < 1e-12:
            continue
        wx, wz = a[0] - c[0], a[1] - c[1]
        t = (wx * ez - wz * ex) / den
        u = (wx * d[1] - wz * d[0]) / den
        if t >= 0 and -1e-9 <= u <= 1 + 1e-9:
            best = min(best, t)
    return best


def main(argv):
    dirs, classes = [], WALL
    it = iter(argv)
    for a in it:
        if a == '--classes':
            classes = set(next(it).split(','))
        else:
            dirs.append(a)
    if not dirs:
        sys.exit(__doc__)
    kinds, failing, total, gaps = (collections.Counter(), collections.Counter(),
                                   collections.Counter(), [])
    rooms = 0
    for scene in scenes(dirs):
        rooms += 1
        polys = scene['floor']['polygons']
        for o in scene['objects']:
            if o['class'] not in classes:
                continue
            c = (o['position'][0], o['position'][2])
            front = (math.sin(o['yaw']), math.cos(o['yaw']))
            right = (front[1], -front[0])
            hx, hz = o['half_size'][0], o['half_size'][2]
            g = {}
            for p in polys:
                for k, d, h in [('back', (-front[0], -front[1]), hz), ('front', front, hz),
                                ('right', right, hx), ('left', (-right[0], -right[1]), hx)]:
                    g[k] = min(g.get(k, math.inf), ray(p, c, d) - h)
            total[o['class']] += 1
            side = min(g['left'], g['right'])
            if g['back'] <= min(g['front'], side) + TOL:
                continue
            failing[o['class']] += 1
            if g['front'] < min(g['back'], side):
                kind = 'front nearest (turned 180 degrees)'
            elif g['back'] < 0.3:
                kind = 'in a corner: back within 0.3 m, a side nearer'
            elif side < 0.3:
                kind = 'a side at a wall, the back away'
            else:
                kind = 'away from every wall'
            kinds[kind] += 1
            gaps.append((o['class'], round(g['back'], 2), round(side, 2), round(g['front'], 2)))
    n, bad = sum(total.values()), sum(failing.values())
    print(f'{rooms} scenes, {n} wall objects, {bad} failing '
          f'({100.0 * (n - bad) / max(n, 1):.1f}% with the back to the nearest wall)')
    for k, v in kinds.most_common():
        print(f'  {v:5d}  {k}')
    for c, v in failing.most_common():
        print(f'  {c}: {v} of {total[c]}')
    random.seed(0)
    print('sample (class, back, side, front gaps in m):', random.sample(gaps, min(12, len(gaps))))


if __name__ == '__main__':
    main(sys.argv[1:])
