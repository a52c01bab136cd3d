#!/usr/bin/python3
"""Plain PyTorch reference of the COFS network, its sampler and its training step.

What it is for: test and benchmark tooling for cofs (never a runtime dependency). It is
the network written the way a researcher would write it in PyTorch, from the paper
(Para et al., COFS, and its supplement) and from the documented choices of the C++
code (ATISS-style value encoding, post-/pre-norm GELU layers, PixelCNN++ mixture). It
deliberately uses PyTorch's own building blocks where they exist (nn.MultiheadAttention
with its fused in_proj, nn.Embedding, nn.LayerNorm, nn.BatchNorm2d, F.cross_entropy,
torch.optim.AdamW, clip_grad_norm_) instead of re-deriving the C++ arithmetic, so that
agreement means two independent implementations compute the same function. Parameter
names are the C++ checkpoint keys (e.g. "encoder_layers.0.self_attn.in_proj_weight").

Two commands (run it with Debian's /usr/bin/python3 and python3-torch, torch 1.13):

  cofs_reference.py check FILE.npz
      FILE.npz is written by tests/model/reference_parity_test.cpp: a small CofsModel's
      config, weights, inputs, outputs, per-token NLL, loss, gradients, optimizer step,
      eval-mode outputs and sampler runs. Rebuilds the network from the stored config,
      loads the weights, recomputes everything and prints the max abs diff per quantity;
      exits 1 naming the first quantity out of tolerance.

  cofs_reference.py bench [--config configs/bedroom.yaml | cofs_bench.json] [--threads 1]
                          [--k 8] [--repeats 5] [--train-batch 32] [--train-steps 3]
                          [--json OUT]
      Times the paper configuration (random weights): the exact sampler (refresh per
      token, the whole prefix recomputed every token) with the floor feature computed
      once per layout and naively at every step, the object / once refresh modes, batch
      1; and one training step (forward, backward, clipping, AdamW) at a fixed k.

Not a second implementation of cofs: no data loading, no plausibility guard, no
incremental decoding (that is what the C++ cache is compared against).

Shape letters (as src/model/model_config.h): B batch, K objects (padded), T = 8 K
condition tokens, S = T + 1 decoder positions, D d_model, C classes, M mixture
components. Token order per object: class, tx, ty, tz, sx, sy, sz, yaw.

Notes where the C++ and the paper differ (also in the parity report):
  * gamma: the paper writes sin/cos(2^k pi b), k < 128 (overflows float32 beyond
    k ~ 24); cofs uses ATISS's FixedPositionalEncoding (sigma_i = 2 pi 10^(2i/D), sines
    then cosines, not interleaved) or, by default, a geometric ladder from pi/2 to
    ATISS's top frequency (a documented deviation).
  * norm_first (pre-norm, not the paper's configuration) has no final LayerNorm after
    the last encoder / decoder layer, unlike the usual pre-LN transformer (GPT-2's ln_f,
    nn.TransformerEncoder(norm=...)): the un-normalised residual stream is the memory
    and feeds the heads. Reproduced here (the parameter names must match) but flagged.
  * the class head has C + 1 outputs (classes and EOS); the paper says "the number of
    classes"; the EOS logit is trained but never sampled (k is given).
"""

import argparse
import json
import math
import os
import statistics
import sys
import time
from dataclasses import dataclass, fields

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

TOKENS_PER_OBJECT = 8
ATISS_MIN_FREQ = 2.0 * math.pi
MIXTURE_BINS = 256
MIN_LOG_SCALE = -7.0


# ----------------------------------------------------------------------------- config


@dataclass
class ModelConfig:
    n_classes: int = 21
    max_objects: int = 13
    d_model: int = 256
    n_heads: int = 4
    d_ff: int = 1024
    n_encoder_layers: int = 4
    n_decoder_layers: int = 4
    dropout: float = 0.1
    norm_first: bool = False
    n_mixtures: int = 10
    head_hidden: int = 512
    head_hidden2: int = 256
    resnet_width: int = 64
    mask_size: int = 64
    value_encoding_dims: int = 256
    value_encoding_min_freq: float = math.pi / 2
    object_summary: bool = False
    attribute_order: str = "translation,size,angle"
    occupancy: bool = False
    occupancy_frame: list = None  # lo, hi of tx, tz, sx, sz, yaw; the mask's half-side
    translation_grid: int = 0  # the spatial translation head's G (0: the paper's MLP head)
    translation_fit: bool = False  # the grid's footprint-fit term (needs sizes before translation)
    translation_fit_footprint: str = "own"  # "class": the class's median footprint, both quarter turns
    class_footprints: list = None  # "class": half sizes x, z (metres) per class
    class_footprint_quantile: float = 0.05  # the quantile class_footprints were measured at
    class_footprint_quantile_z: float = -1.0  # ... their depths (negative: as above)
    class_footprint_quantile_by_class: dict = None  # per-class {name: [q] or [q, qz]}
    class_overhead: list = None  # "class": 1 for a ceiling class (left out of the term)
    angle_fit: bool = False  # the yaw fit: each yaw component's logit less w(h) * wall penalty
    angle_fit_overlap: bool = False  # ... plus the area over the floor objects drawn before
    angle_fit_walls: str = "all"  # "wall_standing": the wall part for angle_fit_wall_classes only
    angle_fit_wall_classes: list = None  # "wall_standing": 1 for a class the wall part applies to

    @property
    def decoder_tokens(self):
        """Decoder slot r of an object -> the token it carries (0 class, 1 + a attribute a)."""
        groups = {"translation": [1, 2, 3], "size": [4, 5, 6], "angle": [7]}
        return [0] + [t for g in self.attribute_order.split(",") for t in groups[g]]

    @property
    def end_token(self):
        return self.n_classes

    @property
    def sos_token(self):
        return self.n_classes + 1

    @property
    def mask_token(self):
        return self.n_classes + 2

    @property
    def n_positions(self):
        return TOKENS_PER_OBJECT * self.max_objects + 1

    @staticmethod
    def from_dict(d):
        known = {f.name: f.type for f in fields(ModelConfig)}
        unknown = set(d) - set(known)
        if unknown:
            raise ValueError(f"unknown model config fields {sorted(unknown)}")
        return ModelConfig(**d)


# ----------------------------------------------------------------------------- gamma


def value_encoding(x, dims, min_freq):
    """gamma(x) = [sin(sigma_i x) (i < dims/2), cos(sigma_i x) (i < dims/2)].
    min_freq = 2 pi: ATISS's FixedPositionalEncoding, sigma_i = 2 pi / 0.1^(2 i / dims).
    Otherwise a geometric ladder from min_freq to ATISS's top frequency 2 pi 10^((dims-2)/dims).
    x: (...) -> (..., dims)"""
    half = dims // 2
    i = torch.arange(half, dtype=torch.float32)
    if min_freq == ATISS_MIN_FREQ:
        sigma = 2.0 * math.pi / torch.pow(torch.tensor(0.1), 2.0 * i / dims)
    else:
        top = 2.0 * math.pi * 10.0 ** ((dims - 2) / dims)
        sigma = min_freq * (top / min_freq) ** (i / (half - 1))
    arg = x.float().unsqueeze(-1) * sigma  # (..., dims/2)
    return torch.cat([torch.sin(arg), torch.cos(arg)], dim=-1)


# ----------------------------------------------------------------------------- mixture


def split_mixture(params):
    """params (..., 3M) -> logits, means, log-scales (..., M) each (log-scales >= -7)."""
    logits, means, log_scales = params.chunk(3, dim=-1)
    return logits, means, torch.clamp(log_scales, min=MIN_LOG_SCALE)


def mixture_nll(params, x):
    """Discretised mixture of logistics (PixelCNN++, one channel, 256 levels on [-1, 1]).
    params (..., 3M), x (...) -> NLL (...) in nats."""
    logits, means, log_scales = split_mixture(params)
    x = x.unsqueeze(-1)  # (..., 1)
    centered = x - means
    inv_s = torch.exp(-log_scales)
    half_bin = 1.0 / (MIXTURE_BINS - 1)
    plus_in = inv_s * (centered + half_bin)
    min_in = inv_s * (centered - half_bin)
    cdf_delta = torch.sigmoid(plus_in) - torch.sigmoid(min_in)
    log_cdf_plus = plus_in - F.softplus(plus_in)  # leftmost bin: log CDF(x + half bin)
    log_one_minus_cdf_min = -F.softplus(min_in)  # rightmost bin: log(1 - CDF(x - half bin))
    mid_in = inv_s * centered
    log_pdf_mid = mid_in - log_scales - 2.0 * F.softplus(mid_in)
    log_inner = torch.where(cdf_delta > 1e-5, torch.log(torch.clamp(cdf_delta, min=1e-12)),
                            log_pdf_mid - math.log((MIXTURE_BINS - 1) / 2))
    log_probs = torch.where(x < -0.999, log_cdf_plus,
                            torch.where(x > 0.999, log_one_minus_cdf_min, log_inner))
    return -torch.logsumexp(log_probs + F.log_softmax(logits, dim=-1), dim=-1)


def mixture_bin_probs(params, bins=MIXTURE_BINS):
    """Probability of each bin (..., bins); the edge bins reach to -inf / +inf."""
    logits, means, log_scales = split_mixture(params)
    centres = torch.linspace(-1.0, 1.0, bins).unsqueeze(-1)  # (bins, 1)
    half_bin = 1.0 / (bins - 1)
    mu, s = means.unsqueeze(-2), torch.exp(log_scales).unsqueeze(-2)  # (..., 1, M)
    upper = torch.sigmoid((centres + half_bin - mu) / s)
    lower = torch.sigmoid((centres - half_bin - mu) / s)
    upper[..., -1, :] = 1.0
    lower[..., 0, :] = 0.0
    weights = torch.softmax(logits, dim=-1).unsqueeze(-2)
    return ((upper - lower) * weights).sum(-1)


def mixture_sample(params, temperature, generator):
    """ATISS's sampler: a component by Gumbel-max on logits / T, then the logistic's inverse
    CDF with scale s T; clipped to [-1, 1]. params (B, 3M) -> (B)."""
    logits, means, log_scales = split_mixture(params)
    t = max(temperature, 1e-4)
    u = torch.empty_like(logits).uniform_(1e-5, 1.0 - 1e-5, generator=generator)
    component = torch.argmax(logits / t - torch.log(-torch.log(u)), dim=-1, keepdim=True)
    mu = means.gather(-1, component).squeeze(-1)
    log_s = log_scales.gather(-1, component).squeeze(-1)
    v = torch.empty_like(mu).uniform_(1e-5, 1.0 - 1e-5, generator=generator)
    x = mu + torch.exp(log_s) * t * (torch.log(v) - torch.log1p(-v))
    return x.clamp(-1.0, 1.0)


def mixture_mode(params):
    logits, means, _ = split_mixture(params)
    return means.gather(-1, logits.argmax(-1, keepdim=True)).squeeze(-1).clamp(-1.0, 1.0)


# ----------------------------------------------------------------------------- g_psi


class BasicBlock(nn.Module):
    def __init__(self, cin, cout, stride):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.downsample = None
        if stride != 1 or cin != cout:
            self.downsample = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False),
                                            nn.BatchNorm2d(cout))

    def forward(self, x):
        y = self.bn2(self.conv2(F.relu(self.bn1(self.conv1(x)))))
        return F.relu(y + (x if self.downsample is None else self.downsample(x)))


class ResNet18(nn.Module):
    """torchvision's ResNet-18 layout on a 1-channel mask, the fc to D. (B, 1, m, m) -> (B, D)"""

    def __init__(self, width, out_features):
        super().__init__()
        w = width
        self.conv1 = nn.Conv2d(1, w, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(w)

        def layer(cin, cout, stride):
            return nn.Sequential(BasicBlock(cin, cout, stride), BasicBlock(cout, cout, 1))

        self.layer1 = layer(w, w, 1)
        self.layer2 = layer(w, 2 * w, 2)
        self.layer3 = layer(2 * w, 4 * w, 2)
        self.layer4 = layer(4 * w, 8 * w, 2)
        self.fc = nn.Linear(8 * w, out_features)

    def forward(self, x):
        y = F.max_pool2d(F.relu(self.bn1(self.conv1(x))), 3, 2, 1)  # (B, w, m/4, m/4)
        y = self.layer4(self.layer3(self.layer2(self.layer1(y))))  # (B, 8w, m/32, m/32)
        return self.fc(torch.flatten(F.adaptive_avg_pool2d(y, 1), 1))  # (B, D)


# ----------------------------------------------------------------------------- layers


class EncoderLayer(nn.Module):
    """BART / ATISS (fast-transformers) encoder layer: self-attention, GELU feed-forward,
    post-norm (or pre-norm). x (B, T, D), pad (B, T) bool (True = padding)."""

    def __init__(self, d, heads, d_ff, p, norm_first):
        super().__init__()
        self.norm_first = norm_first
        self.self_attn = nn.MultiheadAttention(d, heads, dropout=p, batch_first=True)
        self.linear1 = nn.Linear(d, d_ff)
        self.linear2 = nn.Linear(d_ff, d)
        self.norm1 = nn.LayerNorm(d)
        self.norm2 = nn.LayerNorm(d)
        self.dropout = nn.Dropout(p)

    def _sa(self, x, pad):
        return self.dropout(self.self_attn(x, x, x, key_padding_mask=pad, need_weights=False)[0])

    def _ff(self, x):
        return self.dropout(self.linear2(self.dropout(F.gelu(self.linear1(x)))))

    def forward(self, x, pad):
        if self.norm_first:
            x = x + self._sa(self.norm1(x), pad)
            return x + self._ff(self.norm2(x))
        x = self.norm1(x + self._sa(x, pad))
        return self.norm2(x + self._ff(x))


class DecoderLayer(nn.Module):
    """Causal self-attention, cross-attention over the memory, GELU feed-forward.
    x (B, S, D), memory (B, T + 1, D), causal (S, S) bool (True = blocked),
    memory_pad (B, T + 1) bool."""

    def __init__(self, d, heads, d_ff, p, norm_first):
        super().__init__()
        self.norm_first = norm_first
        self.self_attn = nn.MultiheadAttention(d, heads, dropout=p, batch_first=True)
        self.cross_attn = nn.MultiheadAttention(d, heads, dropout=p, batch_first=True)
        self.linear1 = nn.Linear(d, d_ff)
        self.linear2 = nn.Linear(d_ff, d)
        self.norm1 = nn.LayerNorm(d)
        self.norm2 = nn.LayerNorm(d)
        self.norm3 = nn.LayerNorm(d)
        self.dropout = nn.Dropout(p)

    def _sa(self, x, causal):
        return self.dropout(self.self_attn(x, x, x, attn_mask=causal, need_weights=False)[0])

    def _ca(self, x, memory, memory_pad):
        out = self.cross_attn(x, memory, memory, key_padding_mask=memory_pad, need_weights=False)[0]
        return self.dropout(out)

    def _ff(self, x):
        return self.dropout(self.linear2(self.dropout(F.gelu(self.linear1(x)))))

    def forward(self, x, memory, causal, memory_pad):
        if self.norm_first:
            x = x + self._sa(self.norm1(x), causal)
            x = x + self._ca(self.norm2(x), memory, memory_pad)
            return x + self._ff(self.norm3(x))
        x = self.norm1(x + self._sa(x, causal))
        x = self.norm2(x + self._ca(x, memory, memory_pad))
        return self.norm3(x + self._ff(x))


# ----------------------------------------------------------------------------- COFS


@dataclass
class ModelInput:
    floor: torch.Tensor  # (B, 1, m, m) float
    cond_cls: torch.Tensor  # (B, K) long: class, or the MASK token
    cond_val: torch.Tensor  # (B, K, 7) float (ignored where masked)
    cond_masked: torch.Tensor  # (B, K, 7) bool
    seq_cls: torch.Tensor  # (B, K) long (teacher forcing)
    seq_val: torch.Tensor  # (B, K, 7) float
    n_objects: torch.Tensor  # (B) long


def footprint_raster(val, c):
    """Beyond the paper (occupancy): soft footprints (..., m, m) of objects (..., 7) in the
    floor mask's frame (row z, column x). Each axis covers a pixel by how far inside its
    centre lies, over one pixel."""
    f = c.occupancy_frame

    def unit(v, i):  # normalised -> metres / radians, as the tokenizer's denormalize
        return (v.clamp(-1, 1) + 1) * (0.5 * (f[2 * i + 1] - f[2 * i])) + f[2 * i]

    tx, tz, yaw = unit(val[..., 0], 0), unit(val[..., 2], 1), unit(val[..., 6], 4)
    hx, hz = unit(val[..., 3], 2).clamp(min=0), unit(val[..., 5], 3).clamp(min=0)
    side, m = f[10], c.mask_size
    px = 2 * side / m
    centres = (torch.arange(m, dtype=torch.float32) + 0.5) * px - side
    dx = centres[None, :] - tx[..., None, None]  # columns are x
    dz = centres[:, None] - tz[..., None, None]  # rows are z
    cs, sn = torch.cos(yaw)[..., None, None], torch.sin(yaw)[..., None, None]
    u, w = cs * dx - sn * dz, sn * dx + cs * dz  # in the object's axes
    return ((hx[..., None, None] - u.abs()) / px + 0.5).clamp(0, 1) * \
        ((hz[..., None, None] - w.abs()) / px + 0.5).clamp(0, 1)


class AngleFit(nn.Module):
    """Beyond the paper (angle_fit): each of the first n_mixtures yaw components' logits
    less w(h) = scale * exp(gate(h)) times a penalty of its mean yaw, read from the floor
    mask: march from the object's centre along its back, front, right and left in steps of
    half a pixel until the bilinear sample drops below 0.5; gap = that reach less the half
    depth (back, front) or width (sides); penalty = (relu(back - min(others) - 0.05) +
    relu(-min(all))) / 0.1, capped at 20."""

    def __init__(self, c):
        super().__init__()
        self.c = c
        self.scale = nn.Parameter(torch.ones(1))
        self.gate = nn.Linear(c.d_model, 1)
        if c.angle_fit_overlap:  # the overlap with the floor objects before, its own weight
            self.overlap_scale = nn.Parameter(torch.ones(1))
            self.overlap_gate = nn.Linear(c.d_model, 1)

    def unit(self, v, i):
        f = self.c.occupancy_frame
        return (v.clamp(-1, 1) + 1) * (0.5 * (f[2 * i + 1] - f[2 * i])) + f[2 * i]

    def gaps(self, floor, val, yaw):
        """floor (N, 1, m, m), val (N, 7), yaw (N, A) radians -> (N, A, 4) metres."""
        side, m = self.c.occupancy_frame[10], self.c.mask_size
        step = side / m
        n_steps = math.ceil(2 * math.sqrt(2) * side / step)
        tx, tz = self.unit(val[:, 0], 0)[:, None, None], self.unit(val[:, 2], 1)[:, None, None]
        hx, hz = self.unit(val[:, 3], 2).clamp(min=0), self.unit(val[:, 5], 3).clamp(min=0)
        d = (torch.arange(n_steps, dtype=torch.float32) + 0.5) * step  # (S)
        sn, cs = torch.sin(yaw)[..., None], torch.cos(yaw)[..., None]  # (N, A, 1)
        out = []
        for (ux, uz), half in [((-sn, -cs), hz), ((sn, cs), hz), ((cs, -sn), hx), ((-cs, sn), hx)]:
            px, pz = (tx + ux * d) / side, (tz + uz * d) / side  # (N, A, S)
            samples = F.grid_sample(floor, torch.stack([px, pz], -1), mode="bilinear",
                                    padding_mode="zeros", align_corners=False)[:, 0]  # (N, A, S)
            reach = (samples >= 0.5).float().cumprod(-1).sum(-1) * step  # (N, A)
            out.append(reach - half[:, None])
        return torch.stack(out, -1)

    def overlap(self, occupied, val, yaw, P=8):
        """angle_fit_overlap: the area (N, A) m^2 that each object's footprint turned to each
        yaw covers of occupied (N, 1, m, m): bilinear samples at P x P points of the turned
        footprint, their mean times its area."""
        side = self.c.occupancy_frame[10]
        tx, tz = self.unit(val[:, 0], 0), self.unit(val[:, 2], 1)
        hx, hz = self.unit(val[:, 3], 2).clamp(min=0), self.unit(val[:, 5], 3).clamp(min=0)
        areas = []
        for a in range(yaw.shape[1]):
            cs, sn = torch.cos(yaw[:, a]), torch.sin(yaw[:, a])
            pts = []
            for i in range(P):
                for j in range(P):
                    lx = ((i + 0.5) * 2 / P - 1) * hx  # along the object's right
                    lz = ((j + 0.5) * 2 / P - 1) * hz  # along its front
                    pts.append(torch.stack([(tx + lx * cs + lz * sn) / side,
                                            (tz - lx * sn + lz * cs) / side], -1))
            grid = torch.stack(pts, 1)[:, None]  # (N, 1, P^2, 2)
            s = F.grid_sample(occupied, grid, mode="bilinear", padding_mode="zeros",
                              align_corners=False)  # (N, 1, 1, P^2)
            areas.append(s.mean((1, 2, 3)) * 4 * hx * hz)
        return torch.stack(areas, 1)

    def forward(self, h, params, floor, val, cls=None):
        k, M = self.c.n_mixtures, params.shape[-1] // 3
        with torch.no_grad():
            yaw = self.unit(params[:, M:M + k], 4)
            g = self.gaps(floor[:, :1], val, yaw)
            back, others = g[..., 0], g[..., 1:].min(-1).values
            pen = ((back - others - 0.05).clamp(min=0) + (-torch.minimum(back, others)).clamp(min=0))
            pen = (pen / 0.1).clamp(max=20.0)
            if self.c.angle_fit_walls == "wall_standing":  # the wall part for these classes only
                C = self.c.n_classes
                walls = torch.tensor(self.c.angle_fit_wall_classes + [0], dtype=pen.dtype)
                pen = pen * walls[torch.where((cls >= 0) & (cls < C), cls, torch.full_like(cls, C))][:, None]
            if self.c.angle_fit_overlap:
                over = (self.overlap(floor[:, 1:2], val, yaw) / 0.05).clamp(max=20.0)
        w = self.scale * torch.exp(self.gate(h).squeeze(-1))  # (N)
        logits = params[:, :k] - w[:, None] * pen
        if self.c.angle_fit_overlap:
            logits = logits - (self.overlap_scale * torch.exp(self.overlap_gate(h).squeeze(-1)))[:, None] * over
        return torch.cat([logits, params[:, k:]], -1)


def angle_fit_floor(floor, seq_cls, seq_val, j, c):
    """The yaw fit's floor input for object j: floor (B, 1, m, m), and with angle_fit_overlap
    also the union of the footprints of the floor objects before j (ceiling classes left out),
    zero where object j itself is a ceiling object: (B, 2, m, m)."""
    if not c.angle_fit_overlap:
        return floor
    C = c.n_classes
    over = c.class_overhead or [0] * C

    def on_floor(ci, none):  # none: what an index outside [0, C) counts as
        table = torch.tensor([not o for o in over] + [none], dtype=torch.bool)
        return table[torch.where((ci >= 0) & (ci < C), ci, torch.full_like(ci, C))]

    cov = footprint_raster(seq_val[:, :j], c)  # (B, j, m, m)
    union = torch.zeros_like(floor[:, 0])
    for i in range(j):  # earlier objects: any but a ceiling class occupies the floor
        keep = on_floor(seq_cls[:, i], True)
        union = torch.where(keep[:, None, None], torch.maximum(union, cov[:, i]), union)
    own = (on_floor(seq_cls[:, j], False).float() if j < seq_cls.shape[1]
           else torch.zeros(floor.shape[0]))
    return torch.cat([floor, (union * own[:, None, None])[:, None]], 1)


def footprint_fit(free, val, G, c):
    """Beyond the paper (translation_fit): log(fit + 1e-3) (N, 1, G, G) for objects (N, 7)
    on free floor (N, 1, m, m): fit(r, i) = the mean of bilinear samples of `free` at 4 x 4
    points spread over the object's footprint (half sizes, yaw) centred at grid cell (r, i)
    of the normalised (tx, tz) square (rows z, columns x)."""
    f = c.occupancy_frame

    def unit(v, i):
        return (v.clamp(-1, 1) + 1) * (0.5 * (f[2 * i + 1] - f[2 * i])) + f[2 * i]

    hx, hz = unit(val[:, 3], 2).clamp(min=0), unit(val[:, 5], 3).clamp(min=0)
    return footprint_fit_metres(free, hx, hz, unit(val[:, 6], 4), G, c)


def class_footprint_fit(free, cls, G, c):
    """translation_fit_footprint "class": minus the area (in 0.05 m^2) that each class's small
    footprint (class_footprints less half a pixel; classes outside [0, C) are points) centred
    at each grid cell covers of 1 - free or of the world outside the mask, at yaw 0 or turned
    a quarter, whichever covers less. The area: an integral image of 1 - free at the
    footprint's corners, read bilinearly between pixel corners."""
    f = c.occupancy_frame
    side, m = f[10], c.mask_size
    px = 2.0 * side / m
    over = c.class_overhead or [0] * c.n_classes
    table = torch.tensor([0.0 if over[i // 2] else max(0.0, h - 0.5 * px)
                          for i, h in enumerate(c.class_footprints)] + [0.0, 0.0],
                         dtype=torch.float32).view(-1, 2)
    cls = torch.where((cls >= 0) & (cls < c.n_classes), cls, torch.full_like(cls, c.n_classes))
    hx, hz = table[cls, 0], table[cls, 1]
    N = cls.shape[0]
    occ = (1 - free[:, 0]).clamp(0, 1) * px * px  # (N, m, m)
    S = torch.zeros(N, m + 1, m + 1)
    S[:, 1:, 1:] = occ.cumsum(1).cumsum(2)

    def area_to(x, z):  # S at points x, z (N, G, G) in metres, bilinear over pixel corners
        u = ((x + side) / px).clamp(0, m)
        v = ((z + side) / px).clamp(0, m)
        u0, v0 = u.floor().clamp(max=m - 1).long(), v.floor().clamp(max=m - 1).long()
        du, dv = u - u0, v - v0
        n = torch.arange(N)[:, None, None]
        return (S[n, v0, u0] * (1 - du) * (1 - dv) + S[n, v0, u0 + 1] * du * (1 - dv)
                + S[n, v0 + 1, u0] * (1 - du) * dv + S[n, v0 + 1, u0 + 1] * du * dv)

    def unit(v, i):
        return (v.clamp(-1, 1) + 1) * (0.5 * (f[2 * i + 1] - f[2 * i])) + f[2 * i]

    centres = (torch.arange(G, dtype=torch.float32) + 0.5) * (2.0 / G) - 1.0
    cz, cx = torch.meshgrid(unit(centres, 1), unit(centres, 0), indexing="ij")  # (G, G)

    def overlap(ax, az):
        ax, az = ax[:, None, None], az[:, None, None]
        x0, x1 = (cx - ax).clamp(-side, side), (cx + ax).clamp(-side, side)
        z0, z1 = (cz - az).clamp(-side, side), (cz + az).clamp(-side, side)
        inside = area_to(x1, z1) - area_to(x0, z1) - area_to(x1, z0) + area_to(x0, z0)
        return inside.clamp(min=0) + (4 * ax * az - (x1 - x0) * (z1 - z0)).clamp(min=0)

    return (-torch.minimum(overlap(hx, hz), overlap(hz, hx)) / 0.05)[:, None]  # (N, 1, G, G)


def footprint_fit_metres(free, hx, hz, yaw, G, c):
    f = c.occupancy_frame

    def unit(v, i):
        return (v.clamp(-1, 1) + 1) * (0.5 * (f[2 * i + 1] - f[2 * i])) + f[2 * i]

    N, S = hx.shape[0], 4
    centres = (torch.arange(G, dtype=torch.float32) + 0.5) * (2.0 / G) - 1.0
    cx, cz = unit(centres, 0), unit(centres, 1)  # metres
    u = (torch.arange(S, dtype=torch.float32) + 0.5) * (2.0 / S) - 1.0
    zr, xi, ua, ub = torch.meshgrid(cz, cx, u, u, indexing="ij")  # (G, G, S, S): row r, column i
    lx, lz = hx[:, None, None, None, None] * ua, hz[:, None, None, None, None] * ub  # (N, G, G, S, S)
    cs, sn = torch.cos(yaw)[:, None, None, None, None], torch.sin(yaw)[:, None, None, None, None]
    wx, wz = xi + cs * lx + sn * lz, zr - sn * lx + cs * lz  # the footprint's points in metres
    grid = torch.stack([wx, wz], -1).view(N, G * G, S * S, 2) / f[10]
    samples = F.grid_sample(free, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    return (samples.mean(-1).view(N, 1, G, G) + 1e-3).log()


def occupancy_scene(inp, c):
    """(B, 2, m, m): the floor mask and the union of the footprints C fixes (tx, tz, sx,
    sz, yaw all given) of objects j < n."""
    B, K = inp.cond_cls.shape
    given = ~inp.cond_masked[:, :, [0, 2, 3, 5, 6]].any(-1) & (torch.arange(K)[None] < inp.n_objects[:, None])
    union = torch.zeros(B, c.mask_size, c.mask_size)
    cov = footprint_raster(inp.cond_val, c)
    for j in range(K):
        union = torch.where(given[:, j, None, None], torch.maximum(union, cov[:, j]), union)
    return torch.stack([inp.floor[:, 0], union], dim=1)


class OccupancyEncoder(nn.Module):
    """(N, 3, m, m) -> (N, D): four 3x3 stride-2 convolutions, ReLU, a Linear. With
    maps=True also the input and the first three hidden maps (the translation grid's)."""

    def __init__(self, c):
        super().__init__()
        self.conv1 = nn.Conv2d(3, 16, 3, 2, 1)
        self.conv2 = nn.Conv2d(16, 32, 3, 2, 1)
        self.conv3 = nn.Conv2d(32, 64, 3, 2, 1)
        self.conv4 = nn.Conv2d(64, 64, 3, 2, 1)
        self.out = nn.Linear(64 * (c.mask_size // 16) ** 2, c.d_model)

    def forward(self, x, maps=False):
        hidden = [x]
        for conv in (self.conv1, self.conv2, self.conv3, self.conv4):
            hidden.append(F.relu(conv(hidden[-1])))
        out = self.out(hidden[-1].flatten(1))
        return (out, hidden[:4]) if maps else out


class TranslationGrid(nn.Module):
    """Beyond the paper (translation_grid = G): tx and tz are mixtures of G logistics, one
    per cell of a G x G grid over the normalised (tx, tz) square (rows z, columns x). The
    cells' features come from the occupancy raster and CNN maps, sampled at the cell
    centres; a component's weight is a bilinear form of the decoder state and its cell's
    features plus positional features. tx: column i weighs logsumexp over its rows; its
    mean offset and log-scale are the rows' values weighted by the row posterior. tz given
    tx: the column at tx (linear between column centres) over the rows."""
    CHANNELS, FREQS = 32, 5

    def __init__(self, c):
        super().__init__()
        G, CL = c.translation_grid, self.CHANNELS
        self.G = G
        self.fit = c.translation_fit
        if self.fit:  # the weight of log(fit) in every cell's logit
            self.fit_scale = nn.Parameter(torch.ones(1))
            if c.translation_fit_footprint == "class":  # a per-state factor exp(gate(h))
                self.fit_gate = nn.Linear(c.d_model, 1)
        self.gated = self.fit and c.translation_fit_footprint == "class"
        self.proj0, self.proj1 = nn.Conv2d(3, CL, 1), nn.Conv2d(16, CL, 1)
        self.proj2, self.proj3 = nn.Conv2d(32, CL, 1), nn.Conv2d(64, CL, 1)
        self.mix = nn.Conv2d(CL, CL, 1)
        n_pos = 4 * self.FREQS + 1
        self.query_x = nn.Linear(c.d_model, 3 * (CL + n_pos))
        self.query_z = nn.Linear(c.d_model, 3 * (CL + n_pos))
        f = c.occupancy_frame
        centres = (torch.arange(G, dtype=torch.float32) + 0.5) * (2.0 / G) - 1.0
        to_mask = lambda v, lo, hi: ((v + 1) * 0.5 * (hi - lo) + lo) / f[10]
        zz, xx = torch.meshgrid(to_mask(centres, f[2], f[3]), to_mask(centres, f[0], f[1]), indexing="ij")
        self.register_buffer("centres", centres)
        self.register_buffer("sample_points", torch.stack([xx, zz], -1)[None])  # (1, G, G, 2)
        cz, cx = torch.meshgrid(centres, centres, indexing="ij")
        self.register_buffer("positional", self.positional_features(cx, cz))  # (C_P, G, G)

    @classmethod
    def positional_features(cls, x, z):
        """(...) x and z -> (C_P, ...): sin and cos of x, then of z, at pi/2 .. 8 pi; a 1."""
        freqs = [math.pi * 0.5 * 2 ** i for i in range(cls.FREQS)]
        feats = [torch.sin(w * x) for w in freqs] + [torch.cos(w * x) for w in freqs]
        feats += [torch.sin(w * z) for w in freqs] + [torch.cos(w * z) for w in freqs]
        return torch.stack(feats + [torch.ones_like(x)], 0)

    def cells(self, maps):
        """maps: raster (N, 3, m, m) and the CNN's first three maps -> (N, C_L, G, G)."""
        points = self.sample_points.expand(maps[0].shape[0], -1, -1, -1)
        at = lambda t: F.grid_sample(t, points, mode="bilinear", padding_mode="zeros", align_corners=False)
        total = sum(at(proj(t)) for proj, t in zip((self.proj0, self.proj1, self.proj2, self.proj3), maps))
        return self.mix(F.relu(total))

    def _parts(self, query, h):
        q = query(h).view(h.shape[0], 3, -1)  # (N, 3, C_L + C_P)
        return q[:, :, :self.CHANNELS], q[:, :, self.CHANNELS:]

    def _params(self, logits, offset, raw_scale):
        w = 2.0 / self.G
        means = self.centres + 0.5 * w * torch.tanh(offset)
        return torch.cat([logits, means, math.log(w) - F.softplus(raw_scale)], -1)

    def fit_weight(self, h):
        """The fit term's weight (N): fit_scale, times exp(fit_gate(h)) with the class footprint."""
        w = self.fit_scale.expand(h.shape[0])
        return w * torch.exp(self.fit_gate(h)[:, 0]) if self.gated else w

    def tx(self, h, cells):
        """h (N, D), cells (N, C_L [+ log fit], G, G) -> tx mixture params (N, 3G)."""
        ql, qp = self._parts(self.query_x, h)
        s = torch.einsum("nkc,ncrx->nkrx", ql, cells[:, :self.CHANNELS]) + \
            torch.einsum("nkc,crx->nkrx", qp, self.positional)
        logits = s[:, 0] + self.fit_weight(h)[:, None, None] * cells[:, self.CHANNELS] if self.fit else s[:, 0]
        post = torch.softmax(logits, dim=1)  # over each column's rows
        return self._params(torch.logsumexp(logits, dim=1), (post * s[:, 1]).sum(1), (post * s[:, 2]).sum(1))

    def tz(self, h, cells, tx):
        """h (N, D), cells (N, C_L, G, G), tx (N) -> tz mixture params (N, 3G)."""
        N, G = h.shape[0], self.G
        x = tx.clamp(-1, 1)
        points = torch.stack([x[:, None].expand(N, G), self.centres[None].expand(N, G)], -1)[:, :, None]
        column = F.grid_sample(cells, points, mode="bilinear", padding_mode="border",
                               align_corners=False)[..., 0]  # (N, C_L, G)
        pe = self.positional_features(x[:, None].expand(N, G), self.centres[None].expand(N, G))  # (C_P, N, G)
        ql, qp = self._parts(self.query_z, h)
        s = torch.einsum("nkc,ncr->nkr", ql, column[:, :self.CHANNELS]) + torch.einsum("nkc,cnr->nkr", qp, pe)
        logits = s[:, 0] + self.fit_weight(h)[:, None] * column[:, self.CHANNELS] if self.fit else s[:, 0]
        return self._params(logits, s[:, 1], s[:, 2])


def pad_mixture(params, m):
    """(..., 3k) -> (..., 3m): components k..m-1 with logit -1e4 (no mass), mean 0, log-scale 0."""
    logits, means, log_scales = params.chunk(3, dim=-1)
    extra = m - logits.shape[-1]
    if extra == 0:
        return params
    pad = lambda t, v: torch.cat([t, torch.full(t.shape[:-1] + (extra,), v)], -1)
    return torch.cat([pad(logits, -1e4), pad(means, 0.0), pad(log_scales, 0.0)], -1)


def mlp_head(c):
    return nn.Sequential(nn.Linear(c.d_model, c.head_hidden), nn.ReLU(),
                         nn.Linear(c.head_hidden, c.head_hidden2), nn.ReLU(),
                         nn.Linear(c.head_hidden2, 3 * c.n_mixtures))


class Cofs(nn.Module):
    def __init__(self, c: ModelConfig):
        super().__init__()
        assert c.value_encoding_dims == c.d_model
        self.c = c
        d = c.d_model
        self.boundary_encoder = ResNet18(c.resnet_width, d)  # g_psi
        self.class_embedding = nn.Embedding(c.n_classes + 3, d)  # E_class: C, EOS, SOS, MASK
        self.attribute_embedding = nn.Embedding(TOKENS_PER_OBJECT, d)  # E_r
        self.object_embedding = nn.Embedding(c.max_objects, d)  # E_o
        self.position_embedding = nn.Embedding(c.n_positions, d)  # E_p
        if c.object_summary:  # beyond the paper: all of an object's tokens, in one place
            self.object_summary = nn.Linear(TOKENS_PER_OBJECT * d, d)
        if c.occupancy:  # beyond the paper: a raster of what the room holds so far
            self.occupancy = OccupancyEncoder(c)
        if c.translation_grid:  # beyond the paper: tx and tz over the raster's cells
            self.translation_grid = TranslationGrid(c)
        if c.angle_fit:  # beyond the paper: the yaw's components weighed by the walls
            self.angle_fit = AngleFit(c)

        self.encoder_layers = nn.ModuleList(
            [EncoderLayer(d, c.n_heads, c.d_ff, c.dropout, c.norm_first) for _ in range(c.n_encoder_layers)])
        self.decoder_layers = nn.ModuleList(
            [DecoderLayer(d, c.n_heads, c.d_ff, c.dropout, c.norm_first) for _ in range(c.n_decoder_layers)])
        self.class_head = nn.Linear(d, c.n_classes + 1)
        self.translation_head = mlp_head(c)
        self.size_head = mlp_head(c)
        self.angle_head = mlp_head(c)

    def gamma(self, cls, val):
        """Token embeddings gamma(b) (B, K, 8, D): E_class for the class token, the value
        encoding for the 7 continuous ones."""
        c = self.c
        return torch.cat([self.class_embedding(cls).unsqueeze(2),
                          value_encoding(val, c.value_encoding_dims, c.value_encoding_min_freq)], dim=2)

    def boundary_feature(self, floor):
        return self.boundary_encoder(floor)  # (B, D)

    def encode(self, inp, boundary=None):
        """g_phi: [g_psi(floor); gamma(c_i) + E_r + E_o] -> memory (B, T + 1, D), pad (B, T + 1)."""
        c = self.c
        B, K = inp.cond_cls.shape
        if boundary is None:
            boundary = self.boundary_feature(inp.floor)
        tok = self.gamma(inp.cond_cls, inp.cond_val)  # (B, K, 8, D)
        masked = torch.cat([(inp.cond_cls == c.mask_token).unsqueeze(-1), inp.cond_masked], dim=-1)
        tok = torch.where(masked.unsqueeze(-1), self.class_embedding.weight[c.mask_token], tok)
        tok = tok + self.attribute_embedding.weight[None, None] + self.object_embedding.weight[:K][None, :, None]
        x = torch.cat([boundary.unsqueeze(1), tok.reshape(B, K * TOKENS_PER_OBJECT, -1)], dim=1)
        obj_pad = torch.arange(K)[None] >= inp.n_objects[:, None]  # (B, K)
        pad = torch.cat([torch.zeros(B, 1, dtype=torch.bool),
                         obj_pad.repeat_interleave(TOKENS_PER_OBJECT, dim=1)], dim=1)
        for layer in self.encoder_layers:
            x = layer(x, pad)
        return x, pad

    def decode(self, memory, memory_pad, seq_cls, seq_val, length, scene=None):
        """f_theta over positions [0, length): SOS, then tokens of S shifted by one, + E_p.
        With occupancy, scene = occupancy_scene(C) (B, 2, m, m)."""
        c = self.c
        B, K = seq_cls.shape
        emb = self.gamma(seq_cls, seq_val)  # (B, K, 8, D), the fixed token order
        tok = emb[:, :, c.decoder_tokens].reshape(B, K * TOKENS_PER_OBJECT, -1)  # decoder order
        sos = self.class_embedding.weight[c.sos_token].expand(B, 1, -1)
        x = torch.cat([sos, tok[:, :length - 1]], dim=1) + self.position_embedding.weight[:length]
        if c.object_summary:
            # Position 8 (j + 1) reads object j's last token: it also gets a
            # projection of the object's 8 token embeddings.
            summary = self.object_summary(emb.reshape(B, K, -1))  # (B, K, D)
            add = torch.zeros_like(x)
            for j in range(K):
                p = TOKENS_PER_OBJECT * (j + 1)
                if p < length:
                    add[:, p] = summary[:, j]
            x = x + add
        if c.occupancy:
            feats, self.last_cells = self.occupancy_features(seq_cls, seq_val, scene)
            x = x + feats.repeat_interleave(TOKENS_PER_OBJECT, 1)[:, :length]
        causal = torch.triu(torch.ones(length, length, dtype=torch.bool), diagonal=1)
        for layer in self.decoder_layers:
            x = layer(x, memory, causal, memory_pad)
        return x  # (B, length, D)

    def occupancy_features(self, seq_cls, seq_val, scene):
        """Object j's positions 8j .. 8j + 7 (the end's, 8K, for j = K) see the floor, the
        union of the footprints of objects 0..j-1 and C's fixed footprints: their features
        (B, K + 1, D) and, with the grid, the cells (B, K + 1, C_L, G, G) (else None)."""
        B, K = seq_val.shape[:2]
        cov = footprint_raster(seq_val, self.c)  # (B, K, m, m)
        union = torch.zeros_like(scene[:, 0])
        feats, cells = [], []
        for j in range(K + 1):
            raster = torch.stack([scene[:, 0], union, scene[:, 1]], dim=1)
            if self.c.translation_grid:
                f, maps = self.occupancy(raster, maps=True)
                cl = self.translation_grid.cells(maps)
                if self.c.translation_fit:  # object j's footprint on the floor minus objects < j
                    free = (scene[:, 0] * (1 - union))[:, None]
                    if self.c.translation_fit_footprint == "class":
                        cls = seq_cls[:, j] if j < K else torch.full_like(seq_cls[:, 0], -1)
                        if self.c.class_overhead:  # only the floor objects before j occupy
                            C = self.c.n_classes  # index C: not a class, on the floor
                            over = torch.tensor(self.c.class_overhead + [0], dtype=torch.bool)
                            on_floor = torch.zeros_like(scene[:, 0])
                            for i in range(j):
                                ci = seq_cls[:, i]
                                keep = ~over[torch.where((ci >= 0) & (ci < C), ci, torch.full_like(ci, C))]
                                on_floor = torch.where(keep[:, None, None],
                                                       torch.maximum(on_floor, cov[:, i]), on_floor)
                            free = (scene[:, 0] * (1 - on_floor))[:, None]
                        fit = class_footprint_fit(free, cls, self.c.translation_grid, self.c)
                    else:
                        val = seq_val[:, j] if j < K else torch.zeros_like(seq_val[:, 0])
                        fit = footprint_fit(free, val, self.c.translation_grid, self.c)
                    cl = torch.cat([cl, fit], 1)
                cells.append(cl)
            else:
                f = self.occupancy(raster)
            feats.append(f)
            if j < K:
                union = torch.maximum(union, cov[:, j])
        return torch.stack(feats, 1), (torch.stack(cells, 1) if cells else None)

    def mixture(self, attr, h, cells=None, tx=None, floor=None, val=None, cls=None):
        """Mixture params (B, 3M) of attribute attr at decoder states h (B, D); the grid's tx
        and tz read the object's cells (B, C_L, G, G), tz also its tx (B); with angle_fit the
        yaw reads the floor (B, 1, m, m), the object's values (B, 7) and class (B)."""
        m = max(self.c.n_mixtures, self.c.translation_grid)
        if self.c.translation_grid and attr in (0, 2):
            grid = self.translation_grid
            return pad_mixture(grid.tx(h, cells) if attr == 0 else grid.tz(h, cells, tx), m)
        p = pad_mixture(self.head_for(attr)(h), m)
        if attr == 6 and self.c.angle_fit:
            p = self.angle_fit(h, p, floor, val, cls)
        return p

    def head_for(self, attr):
        return self.translation_head if attr < 3 else self.size_head if attr < 6 else self.angle_head

    def heads(self, h, K, seq_val=None, floor=None, seq_cls=None):
        """h (B, 8K + 1, D) -> class logits (B, K + 1, C + 1), mixture params (B, K, 7, 3M).
        Position 8j predicts object j's class, 8j + r the token decoder_tokens[r] (in the
        paper's order attribute r - 1), 8K the EOS."""
        B = h.shape[0]
        slots = h[:, :K * TOKENS_PER_OBJECT].reshape(B, K, TOKENS_PER_OBJECT, -1)
        order = self.c.decoder_tokens  # decoder slot r predicts token order[r]
        slots = slots[:, :, [order.index(t) for t in range(TOKENS_PER_OBJECT)]]  # fixed order
        cls_logits = self.class_head(torch.cat([slots[:, :, 0], h[:, K * TOKENS_PER_OBJECT:]], dim=1))
        if not self.c.translation_grid and not self.c.angle_fit:
            mix = torch.cat([self.translation_head(slots[:, :, 1:4]), self.size_head(slots[:, :, 4:7]),
                             self.angle_head(slots[:, :, 7:8])], dim=2)
            return cls_logits, mix
        floors = None if floor is None else torch.stack(
            [angle_fit_floor(floor, seq_cls, seq_val, j, self.c) for j in range(K)], 1
        ).reshape(B * K, -1, *floor.shape[2:])  # (B K, 1 or 2, m, m)
        # The grid's tx and tz per object (rows b, k flattened), tz given the true tx.
        mix = []
        for a in range(7):
            h_a = slots[:, :, 1 + a].reshape(B * K, -1)
            cells = (self.last_cells[:, :K].reshape(B * K, *self.last_cells.shape[2:])
                     if self.c.translation_grid else None)
            mix.append(self.mixture(a, h_a, cells, seq_val[:, :, 0].reshape(-1), floors,
                                    seq_val.reshape(B * K, 7),
                                    None if seq_cls is None else seq_cls[:, :K].reshape(-1)).view(B, K, -1))
        return cls_logits, torch.stack(mix, 2)

    def forward(self, inp):
        memory, pad = self.encode(inp)
        K = inp.seq_cls.shape[1]
        scene = occupancy_scene(inp, self.c) if self.c.occupancy else None
        return self.heads(self.decode(memory, pad, inp.seq_cls, inp.seq_val, K * TOKENS_PER_OBJECT + 1, scene), K,
                          inp.seq_val, scene[:, :1] if scene is not None else None, inp.seq_cls)

    def token_nll(self, cls_logits, mix, inp):
        """Per-token NLL: class (B, K + 1) with its validity (slot j <= n: object j's class,
        EOS at j = n), continuous (B, K, 7) valid for objects j < n."""
        c = self.c
        B, K = inp.seq_cls.shape
        j = torch.arange(K + 1)[None]
        n = inp.n_objects[:, None]
        cls_ext = torch.cat([inp.seq_cls, torch.zeros(B, 1, dtype=torch.long)], dim=1)
        target = torch.where(j < n, cls_ext, torch.where(j == n, torch.full_like(cls_ext, c.end_token),
                                                         torch.zeros_like(cls_ext)))
        cls_nll = F.cross_entropy(cls_logits.reshape(-1, c.n_classes + 1), target.reshape(-1),
                                  reduction="none").view(B, K + 1)
        return cls_nll, j <= n, mixture_nll(mix, inp.seq_val), j[:, :K] < n

    def loss(self, inp):
        """The training loss: NLL summed over the valid tokens / their number."""
        cls_logits, mix = self(inp)
        cls_nll, cls_valid, cont_nll, obj_valid = self.token_nll(cls_logits, mix, inp)
        total = (cls_nll * cls_valid).sum() + (cont_nll * obj_valid.unsqueeze(-1)).sum()
        count = cls_valid.sum() + obj_valid.sum() * (TOKENS_PER_OBJECT - 1)
        return total / count, (cls_logits, mix, cls_nll, cont_nll)


# ----------------------------------------------------------------------------- training


def train_step(model, optimizer, inp, clip):
    """One step of cofs's trainer: loss, backward, clip_grad_norm_, AdamW."""
    optimizer.zero_grad()
    loss, _ = model.loss(inp)
    loss.backward()
    norm = torch.nn.utils.clip_grad_norm_(model.parameters(), clip)
    optimizer.step()
    return loss.item(), float(norm)


# ----------------------------------------------------------------------------- sampler


@torch.no_grad()
def sample(model, floor, counts, fixed=None, cls=None, val=None, refresh="token", temperature=1.0,
           seed=1, floor_once=True):
    """COFS's sampler (supplement, "Our Sampling"): tokens in sequence order; C starts as MASK
    except the fixed tokens; each sampled token replaces its MASK in C and is appended to S.
    refresh: when the encoder re-runs on the updated C: "token" (every sampled token: the
    paper), "object" (at each object's first sampled token), "once". The decoder
    recomputes the whole prefix at every token. floor_once: g_psi once per layout (else at
    every encoder run, the naive way). Fixed tokens are copied; a step with nothing to
    sample draws nothing. Random numbers come from one torch.Generator(seed), drawn for
    all B rows at every step (rows with nothing to sample discard theirs).
    floor (B, 1, m, m); counts: B object counts; fixed (B, K, 8) bool; cls (B, K) long and
    val (B, K, 7) in [-1, 1] hold the fixed tokens. Returns cls (B, K), val (B, K, 7)."""
    c = model.c
    model.eval()
    B, K = floor.shape[0], max(counts)
    n_objects = torch.tensor(counts, dtype=torch.long)
    fixed = torch.zeros(B, K, TOKENS_PER_OBJECT, dtype=torch.bool) if fixed is None else fixed.clone()
    seq_cls = torch.zeros(B, K, dtype=torch.long) if cls is None else cls.clone()
    seq_val = torch.zeros(B, K, 7) if val is None else val.clone()
    free = ~fixed & (torch.arange(K)[None] < n_objects[:, None]).unsqueeze(-1)  # (B, K, 8)
    cond_cls = torch.where(fixed[:, :, 0], seq_cls, torch.full_like(seq_cls, c.mask_token))
    cond_masked = ~fixed[:, :, 1:]
    generator = torch.Generator().manual_seed(seed)
    boundary = model.boundary_feature(floor) if floor_once else None
    # Occupancy: C's fixed footprints are the ones given at the start.
    scene = occupancy_scene(ModelInput(floor, cond_cls, seq_val, cond_masked.clone(), seq_cls, seq_val, n_objects),
                            c) if c.occupancy else None
    memory = pad = None
    dirty = True
    for j in range(K):
        object_start = True
        for r in range(TOKENS_PER_OBJECT):  # decoder slot r carries token t
            t_r = c.decoder_tokens[r]
            act = free[:, j, t_r]  # (B)
            if not act.any():
                continue
            if memory is None or (dirty and (refresh == "token" or (refresh == "object" and object_start))):
                inp = ModelInput(floor, cond_cls, seq_val, cond_masked, seq_cls, seq_val, n_objects)
                memory, pad = model.encode(inp, boundary)
                dirty = False
            object_start = False
            t = j * TOKENS_PER_OBJECT + r
            h = model.decode(memory, pad, seq_cls, seq_val, t + 1, scene)[:, t]  # (B, D)
            if t_r == 0:
                probs = torch.softmax(model.class_head(h)[:, :c.n_classes] / temperature, dim=-1)
                drawn = torch.multinomial(probs, 1, replacement=False, generator=generator).squeeze(-1)
                seq_cls[:, j] = torch.where(act, drawn, seq_cls[:, j])
                cond_cls[:, j] = torch.where(act, drawn, cond_cls[:, j])
            else:
                a = t_r - 1
                cells = model.last_cells[:, j] if c.translation_grid else None  # object j's (decode set them)
                f = angle_fit_floor(floor, seq_cls, seq_val, j, c) if a == 6 else floor
                drawn = mixture_sample(model.mixture(a, h, cells, seq_val[:, j, 0], f, seq_val[:, j],
                                                     seq_cls[:, j]),
                                       temperature, generator)
                seq_val[:, j, a] = torch.where(act, drawn, seq_val[:, j, a])
                cond_masked[:, j, a] &= ~act
            dirty = True
    return seq_cls, seq_val


# ----------------------------------------------------------------------------- check


class Report:
    def __init__(self):
        self.rows, self.failed = [], []

    def compare(self, name, got, want, atol=1e-4, rtol=1e-4):
        got = torch.as_tensor(got).double()
        want = torch.as_tensor(np.asarray(want)).double()
        if got.shape != want.shape:
            self.rows.append((name, float("nan"), f"shape {tuple(got.shape)} != {tuple(want.shape)}"))
            self.failed.append(name)
            return
        diff = (got - want).abs()
        ok = bool(torch.all(diff <= atol + rtol * want.abs()))
        worst = float(diff.max()) if diff.numel() else 0.0
        self.rows.append((name, worst, "ok" if ok else f"FAIL (atol {atol:g}, rtol {rtol:g})"))
        if not ok:
            self.failed.append(name)

    def require(self, name, ok, message):
        self.rows.append((name, 0.0 if ok else float("nan"), "ok" if ok else "FAIL: " + message))
        if not ok:
            self.failed.append(name)

    def print(self, title):
        print(title)
        for name, worst, status in self.rows:
            print(f"  {name:<44s} max abs diff {worst:10.3e}  {status}")


def tensor(npz, key):
    a = npz[key]
    return torch.from_numpy(np.array(a))


def input_from(npz, prefix):
    g = lambda k: tensor(npz, prefix + k)
    return ModelInput(g("floor").float(), g("cond_cls").long(), g("cond_val").float(),
                      g("cond_masked").bool(), g("seq_cls").long(), g("seq_val").float(), g("n_objects").long())


def load_state(model, npz, param_prefix, buffer_prefix, report):
    """Loads C++ tensors by checkpoint key; the key sets must be equal."""
    own = model.state_dict()
    theirs = {}
    for key in npz.files:
        for prefix in (param_prefix, buffer_prefix):
            if key.startswith(prefix):
                theirs[key[len(prefix):]] = tensor(npz, key)
    missing = sorted(set(own) - set(theirs))
    extra = sorted(set(theirs) - set(own))
    report.require(f"state dict keys ({param_prefix}*)", not missing and not extra,
                   f"missing in the C++ file {missing[:5]}, unknown to the reference {extra[:5]}")
    shapes_ok = [k for k in own if k in theirs and tuple(own[k].shape) != tuple(theirs[k].shape)]
    report.require(f"state dict shapes ({param_prefix}*)", not shapes_ok, f"shape mismatch {shapes_ok[:5]}")
    model.load_state_dict({k: theirs[k].to(own[k].dtype) for k in own if k in theirs}, strict=False)


def compare_named(report, label, npz, prefix, named, atol, rtol):
    """One row: the worst tensor of a family (e.g. every gradient), by name."""
    worst_name, worst, bad = "", 0.0, []
    for name, t in named:
        if t is None:  # e.g. a parameter the reference never uses
            bad.append(name + " (none)")
            continue
        want = tensor(npz, prefix + name).double()
        got = t.detach().double()
        diff = (got - want).abs()
        if diff.numel() and float(diff.max()) >= worst:
            worst, worst_name = float(diff.max()), name
        if not bool(torch.all(diff <= atol + rtol * want.abs())):
            bad.append(name)
    status = "ok" if not bad else f"FAIL (atol {atol:g}, rtol {rtol:g}): {bad[:4]}"
    report.rows.append((f"{label} (worst {worst_name})", worst, status))
    if bad:
        report.failed.append(f"{label}: {bad[0]}")


def check(path):
    torch.set_num_threads(1)
    npz = np.load(path)
    cfg = ModelConfig.from_dict(json.loads(str(npz["config_json"])))
    train = json.loads(str(npz["train_json"]))
    report = Report()
    model = Cofs(cfg)
    model.train()
    if cfg.translation_grid:  # the grid's frame, computed here, against the C++ buffers
        for name in ("centres", "sample_points", "positional"):
            report.compare(f"translation grid {name}", getattr(model.translation_grid, name),
                           npz["buffer/translation_grid." + name], atol=1e-5, rtol=1e-6)  # float sin of <= 8 pi

    # Teacher-forced pass, loss and gradients (train mode: BatchNorm on batch statistics).
    load_state(model, npz, "param/", "buffer/", report)
    inp = input_from(npz, "input/")
    loss, (cls_logits, mix, cls_nll, cont_nll) = model.loss(inp)
    loss.backward()
    report.compare("class logits", cls_logits.detach(), npz["out/cls_logits"])
    report.compare("mixture params", mix.detach(), npz["out/mix_params"])
    report.compare("class NLL per token", cls_nll.detach(), npz["out/nll_cls"])
    report.compare("continuous NLL per token", cont_nll.detach(), npz["out/nll_cont"])
    _, cls_valid, _, obj_valid = model.token_nll(cls_logits, mix, inp)
    report.require("valid-token masks", bool(torch.equal(cls_valid, tensor(npz, "out/cls_valid").bool()) and
                                              torch.equal(obj_valid, tensor(npz, "out/obj_valid").bool())),
                   "cls_valid / obj_valid differ")
    report.compare("loss", loss.detach(), npz["out/loss"])
    compare_named(report, "gradients", npz, "grad/", [(n, p.grad) for n, p in model.named_parameters()],
                  atol=1e-4, rtol=1e-3)
    compare_named(report, "BatchNorm buffers after the pass", npz, "buffer_after/",
                  [(n, b) for n, b in model.named_buffers()], atol=1e-4, rtol=1e-4)

    # The optimizer step on the C++ gradients (isolates the optimizer from gradient
    # rounding: Adam's first step is ~ lr sign(g), so a noise-level gradient would flip).
    with torch.no_grad():
        for n, p in model.named_parameters():
            p.grad.copy_(tensor(npz, "grad/" + n))
    optimizer = torch.optim.AdamW(model.parameters(), lr=train["lr"], weight_decay=train["weight_decay"])
    norm = torch.nn.utils.clip_grad_norm_(model.parameters(), train["grad_clip"])
    report.compare("gradient norm (clip_grad_norm_)", norm, npz["step/grad_norm"], atol=1e-5, rtol=1e-5)
    optimizer.step()
    compare_named(report, "parameters after AdamW", npz, "param_after/", model.named_parameters(),
                  atol=1e-6, rtol=1e-5)

    # Eval mode (running statistics), on the weights after the C++ step.
    load_state(model, npz, "param_after/", "buffer_after/", report)
    model.eval()
    with torch.no_grad():
        boundary = model.boundary_feature(inp.floor)
        memory, _ = model.encode(inp)
        cls_logits, mix = model(inp)
        report.compare("eval: boundary feature", boundary, npz["eval/boundary"])
        report.compare("eval: encoder memory", memory, npz["eval/memory"])
        report.compare("eval: class logits", cls_logits, npz["eval/cls_logits"])
        report.compare("eval: mixture params", mix, npz["eval/mix_params"])
        params = tensor(npz, "eval/mix_params").reshape(-1, 3 * max(cfg.n_mixtures, cfg.translation_grid))
        report.compare("mixture bin probabilities", mixture_bin_probs(params), npz["mixture/bin_probs"],
                       atol=1e-5, rtol=1e-4)
        report.compare("mixture mode", mixture_mode(params), npz["mixture/mode"], atol=1e-5)
        for t_key in sorted(k for k in npz.files if k.startswith("mixture/draws_") and not k.endswith("_json")):
            setting = json.loads(str(npz[t_key + "_json"]))
            g = torch.Generator().manual_seed(setting["seed"])
            report.compare(f"mixture samples (T {setting['temperature']}, seed {setting['seed']})",
                           mixture_sample(params, setting["temperature"], g), npz[t_key], atol=1e-4)

        # Sampler runs: the same generator seed draws the same random numbers, so the
        # layouts agree token by token (classes exactly, values within float rounding).
        lo, hi = tensor(npz, "sampler/bounds_lo").float(), tensor(npz, "sampler/bounds_hi").float()
        floor = tensor(npz, "sampler/floor").float()
        runs = sorted({k.split("/")[1] for k in npz.files if k.startswith("sampler/run")})
        for run in runs:
            s = json.loads(str(npz[f"sampler/{run}/settings_json"]))
            fixed = tensor(npz, f"sampler/{run}/fixed").bool()
            given = tensor(npz, f"sampler/{run}/given_val").float()  # metres / radians
            given_norm = torch.clamp(2 * (torch.maximum(torch.minimum(given, hi), lo) - lo) / (hi - lo) - 1, -1, 1)
            given_norm = torch.where(fixed[:, :, 1:], given_norm, torch.zeros_like(given_norm))
            cls, val = sample(model, floor, s["counts"], fixed, tensor(npz, f"sampler/{run}/given_cls").long(),
                              given_norm, s["refresh"], s["temperature"], s["seed"])
            metres = lo + (val.clamp(-1, 1) + 1) * 0.5 * (hi - lo)
            live = torch.arange(cls.shape[1])[None] < torch.tensor(s["counts"])[:, None]
            want_cls = tensor(npz, f"sampler/{run}/cls").long()
            name = f"sampler {run} ({s['refresh']}, cache {'on' if s['use_cache'] else 'off'}, T {s['temperature']})"
            report.require(name + ": classes", bool(torch.equal(cls[live], want_cls[live])),
                           f"reference {cls.tolist()} vs cofs {want_cls.tolist()}")
            report.compare(name + ": values (m, rad)", metres[live], tensor(npz, f"sampler/{run}/val")[live],
                           atol=2e-3, rtol=1e-4)

    report.print(f"cofs reference parity: {path} (norm_first={cfg.norm_first}, "
                 f"value_encoding_min_freq={cfg.value_encoding_min_freq:.6f})")
    if report.failed:
        more = len(report.failed) - 1
        print(f"MISMATCH: {report.failed[0]}" + (f" (and {more} more)" if more else ""))
        return 1
    print("all quantities within tolerance")
    return 0


# ----------------------------------------------------------------------------- bench


def bench_config(path, n_classes, max_objects):
    """A ModelConfig from a cofs YAML (its network section), a ModelConfig JSON, or the
    JSON `cofs bench --json` writes (the network it timed)."""
    if path.endswith((".yaml", ".yml")):
        import yaml  # python3-yaml
        with open(path) as f:
            network = yaml.safe_load(f)["network"]
        return ModelConfig.from_dict({**network, "n_classes": n_classes, "max_objects": max_objects})
    with open(path) as f:
        d = json.load(f)
    if "model" in d:
        d = d["model"][0]["config"]
    return ModelConfig.from_dict(d)


def median_seconds(fn, repeats):
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_floor(c, batch):
    """A rectangle filling most of the mask (the cost does not depend on it)."""
    m = c.mask_size
    floor = torch.zeros(batch, 1, m, m)
    floor[:, :, m // 6:m - m // 6, m // 10:m - m // 10] = 1.0
    return floor


def random_batch(c, batch, k, generator):
    """B rooms of exactly k objects, C masked with a ratio drawn per room from U(0, 1)."""
    seq_cls = torch.randint(0, c.n_classes, (batch, k), generator=generator)
    seq_val = torch.rand(batch, k, 7, generator=generator) * 2 - 1
    ratio = torch.rand(batch, 1, 1, generator=generator)
    masked = torch.rand(batch, k, 8, generator=generator) < ratio
    cond_cls = torch.where(masked[:, :, 0], torch.full_like(seq_cls, c.mask_token), seq_cls)
    return ModelInput(bench_floor(c, batch), cond_cls, seq_val, masked[:, :, 1:], seq_cls, seq_val,
                      torch.full((batch,), k, dtype=torch.long))


def bench(args):
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    c = bench_config(args.config, args.n_classes, args.max_objects)
    model = Cofs(c)
    n_params = sum(p.numel() for p in model.parameters())
    out = {"runtime": {"torch": torch.__version__, "threads": torch.get_num_threads(),
                       "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "")},
           "config": {f.name: getattr(c, f.name) for f in fields(ModelConfig)},
           "parameters": n_params, "k": args.k, "sampling": [], "training": []}
    print(f"reference: {n_params} parameters, {torch.get_num_threads()} thread(s), k = {args.k}", file=sys.stderr)
    floor = bench_floor(c, 1)
    for name, refresh, floor_once in [("token", "token", True), ("token_naive_floor", "token", False),
                                      ("object", "object", True), ("once", "once", True)]:
        repeats = args.repeats if refresh != "token" or floor_once else max(1, min(args.repeats, 3))
        s = median_seconds(lambda: sample(model, floor, [args.k], refresh=refresh, seed=args.seed,
                                          floor_once=floor_once), repeats)
        out["sampling"].append({"mode": name, "refresh": refresh, "floor_once": floor_once, "batch": 1,
                                "repeats": repeats, "ms_per_layout": 1000 * s})
        print(f"reference sample {name}: {1000 * s:.1f} ms per layout", file=sys.stderr)
    if args.train_batch > 0:
        model.train()
        optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4, weight_decay=1e-3)
        g = torch.Generator().manual_seed(args.seed)
        times = []
        for step in range(args.train_steps + 1):  # step 0: warm-up
            t0 = time.perf_counter()
            train_step(model, optimizer, random_batch(c, args.train_batch, args.k, g), 30.0)
            if step > 0:
                times.append(time.perf_counter() - t0)
        s = statistics.median(times)
        out["training"].append({"batch": args.train_batch, "k": args.k, "steps": args.train_steps,
                                "step_ms": 1000 * s, "samples_per_s": args.train_batch / s})
        print(f"reference training batch {args.train_batch} k={args.k}: {args.train_batch / s:.2f} samples/s "
              f"({1000 * s:.0f} ms per step)", file=sys.stderr)
    text = json.dumps(out, indent=2)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    else:
        print(text)
    return 0


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("check", help="compare with a dump of tests/model/reference_parity_test.cpp")
    p.add_argument("npz")
    b = sub.add_parser("bench", help="time the paper configuration (random weights)")
    b.add_argument("--config", default=os.path.join(os.path.dirname(__file__), "..", "..", "configs", "bedroom.yaml"),
                   help="cofs YAML (network section), ModelConfig JSON, or `cofs bench --json` output")
    b.add_argument("--n-classes", type=int, default=21, help="with a YAML config (bedroom: 21)")
    b.add_argument("--max-objects", type=int, default=13, help="with a YAML config (bedroom: 13)")
    b.add_argument("--threads", type=int, default=1)
    b.add_argument("--k", type=int, default=8, help="objects per layout / training room")
    b.add_argument("--repeats", type=int, default=5, help="sampling runs per mode (median)")
    b.add_argument("--train-batch", type=int, default=32, help="0 = no training step")
    b.add_argument("--train-steps", type=int, default=3, help="timed steps after one warm-up")
    b.add_argument("--seed", type=int, default=1)
    b.add_argument("--json", default="", help="write the results here (default: stdout)")
    args = parser.parse_args()
    if args.command == "check":
        return check(args.npz)
    return bench(args)


if __name__ == "__main__":
    sys.exit(main())
