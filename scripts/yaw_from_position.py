#!/usr/bin/env python3
"""Can the yaw of a wall-standing object be predicted from its position alone?

A 2-layer MLP on the value encoding gamma(tx), gamma(tz) (ATISS's frequencies from 2 pi,
and cofs's from pi / 2) predicts the quarter turn of every wall object of an ATISS-format
dataset. docs/quality.md: 85% test accuracy after 300 steps with either encoding, while
the transformer's yaw ignores the position. Debian's python3-torch and numpy; a
diagnostic, never a runtime dependency.

Usage: /usr/bin/python3 scripts/yaw_from_position.py DATA_DIR [max_rooms]
"""
import glob
import json
import math
import sys

import numpy as np
import torch

WALL = {"double_bed", "single_bed", "kids_bed", "wardrobe", "bookshelf", "shelf", "cabinet",
        "children_cabinet", "tv_stand", "wine_cabinet", "dressing_table", "console_table"}


def encode(x, dims, min_freq):
    half = dims // 2
    i = torch.arange(half, dtype=torch.float32)
    if min_freq is None:  # ATISS
        sigma = 2 * math.pi * 10 ** (2 * i / dims)
    else:
        top = 2 * math.pi * 10 ** ((dims - 2) / dims)
        sigma = min_freq * (top / min_freq) ** (i / (half - 1))
    a = x.unsqueeze(-1) * sigma
    return torch.cat([a.sin(), a.cos()], -1)


def main():
    data = sys.argv[1]
    max_rooms = int(sys.argv[2]) if len(sys.argv) > 2 else 3000
    torch.set_num_threads(1)
    stats = json.loads(open(f"{data}/dataset_stats.txt").read())
    labels = stats["class_labels"]
    scale = max(abs(v) for v in stats["bounds_translations"])
    xs, ys = [], []
    for f in sorted(glob.glob(f"{data}/*/boxes.npz"))[:max_rooms]:
        d = np.load(f)
        cls = d["class_labels"].argmax(-1)
        for i, c in enumerate(cls):
            if labels[c] in WALL:
                t = d["translations"][i]
                xs.append([t[0] / scale, t[2] / scale])
                ys.append(int(round(d["angles"][i, 0] / (math.pi / 2))) % 4)
    x = torch.tensor(xs, dtype=torch.float32)
    y = torch.tensor(ys)
    n = len(y)
    cut = int(0.8 * n)
    print(f"{n} wall objects, quarter-turn counts {torch.bincount(y).tolist()}")
    for name, min_freq in [("ATISS (2 pi)", None), ("cofs (pi / 2)", math.pi / 2)]:
        torch.manual_seed(0)
        feats = torch.cat([encode(x[:, 0], 128, min_freq), encode(x[:, 1], 128, min_freq)], -1)
        mlp = torch.nn.Sequential(torch.nn.Linear(256, 128), torch.nn.ReLU(), torch.nn.Linear(128, 128),
                                  torch.nn.ReLU(), torch.nn.Linear(128, 4))
        opt = torch.optim.Adam(mlp.parameters(), 3e-4)
        for step in range(1, 1001):
            idx = torch.randint(0, cut, (32,))
            loss = torch.nn.functional.cross_entropy(mlp(feats[idx]), y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            if step in (100, 300, 1000):
                with torch.no_grad():
                    acc = (mlp(feats[cut:]).argmax(-1) == y[cut:]).float().mean().item()
                print(f"{name}: step {step}, test accuracy {acc:.3f}")


if __name__ == "__main__":
    main()
