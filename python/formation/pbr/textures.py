"""Procedural textures for the physically based rooms (numpy, linear RGB floats 0-1).

Written for this renderer alone, so that its rooms share nothing with
``formation.render``'s (chequered floor, flat walls): plaster with blotches, wooden
planks, tiles, bricks, cardboard, and posters with stripes and colour patches close to
the mark's own red and blue bands. Every function takes a ``numpy.random.Generator``
and returns an (H, W, 3) float32 array in linear RGB, row 0 on top.
"""

from __future__ import annotations

import cv2
import numpy as np

#: Linear-RGB colours close to the mark's bands and rings (printed red and blue, black,
#: white) and other saturated print colours: the confusers a detector must reject.
MARKISH = [(0.60, 0.04, 0.03), (0.70, 0.10, 0.05), (0.45, 0.02, 0.08), (0.03, 0.08, 0.55),
           (0.05, 0.15, 0.65), (0.02, 0.05, 0.35), (0.02, 0.02, 0.02), (0.80, 0.80, 0.78),
           (0.05, 0.40, 0.08), (0.70, 0.55, 0.05), (0.40, 0.05, 0.45)]


def smooth_noise(rng, h, w, cells):
    """Value noise in [0, 1]: a cells x cells random grid, bicubically upsampled."""
    cy = max(2, int(cells * h / max(h, w)))
    cx = max(2, int(cells * w / max(h, w)))
    g = rng.random((cy, cx)).astype(np.float32)
    out = cv2.resize(g, (w, h), interpolation=cv2.INTER_CUBIC)
    return np.clip(out, 0.0, 1.0)


def _tint(gray, colour):
    return gray[..., None] * np.asarray(colour, np.float32)[None, None, :]


def plaster(rng, size=256):
    """Painted wall: a pale random colour, large blotches and a fine grain."""
    base = rng.uniform(0.35, 0.8, 3) * rng.uniform(0.85, 1.0)
    g = 0.85 + 0.1 * smooth_noise(rng, size, size, 6) + 0.05 * smooth_noise(rng, size, size, 60)
    return _tint(g.astype(np.float32), base)


def planks(rng, size=512):
    """Wooden floor: planks of random shade along x, grain along the plank, dark seams."""
    n = int(rng.integers(5, 10))
    base = np.array([rng.uniform(0.25, 0.5), rng.uniform(0.12, 0.28), rng.uniform(0.04, 0.12)], np.float32)
    img = np.zeros((size, size, 3), np.float32)
    edges = np.linspace(0, size, n + 1).astype(int)
    for k in range(n):
        a, b = edges[k], edges[k + 1]
        grain = smooth_noise(rng, b - a, size, 4)[..., None]
        streak = cv2.resize(rng.random((b - a, 8)).astype(np.float32), (size, b - a), interpolation=cv2.INTER_LINEAR)
        shade = rng.uniform(0.7, 1.2)
        img[a:b] = base * shade * (0.8 + 0.15 * grain + 0.1 * streak[..., None])
        img[a:a + 2] *= 0.35
    return img


def tiles(rng, size=512):
    """Square tiles with grout lines and slightly uneven tile shades."""
    n = int(rng.integers(4, 9))
    base = rng.uniform(0.2, 0.75, 3).astype(np.float32)
    step = size // n
    img = np.empty((size, size, 3), np.float32)
    for i in range(n + 1):
        for j in range(n + 1):
            img[i * step:(i + 1) * step, j * step:(j + 1) * step] = base * rng.uniform(0.85, 1.1)
    grout = rng.uniform(0.15, 0.6)
    w = max(2, step // 25)
    for k in range(0, size, step):
        img[k:k + w] = grout
        img[:, k:k + w] = grout
    return img * (0.9 + 0.1 * smooth_noise(rng, size, size, 30))[..., None]


def bricks(rng, size=512):
    """Brick wall: offset rows of reddish bricks and pale mortar."""
    rows = int(rng.integers(8, 16))
    h = size // rows
    img = np.full((size, size, 3), rng.uniform(0.5, 0.7), np.float32)
    for r in range(rows):
        off = (r % 2) * h
        for x in range(-2 * h + off, size, 2 * h):
            col = np.array([rng.uniform(0.3, 0.55), rng.uniform(0.08, 0.18), rng.uniform(0.04, 0.1)], np.float32)
            img[r * h + 2:(r + 1) * h - 1, max(0, x + 2):max(0, x + 2 * h - 1)] = col
    return img * (0.85 + 0.15 * smooth_noise(rng, size, size, 40))[..., None]


def cardboard(rng, size=128):
    """Brown cardboard with faint corrugation and a printed stripe now and then."""
    base = np.array([rng.uniform(0.3, 0.45), rng.uniform(0.18, 0.28), rng.uniform(0.08, 0.14)], np.float32)
    g = 0.9 + 0.1 * smooth_noise(rng, size, size, 10)
    img = _tint(g.astype(np.float32), base)
    if rng.random() < 0.5:
        a = int(rng.integers(0, size - size // 6))
        img[a:a + size // 8] = np.asarray(MARKISH[rng.integers(len(MARKISH))], np.float32)
    return img


def poster(rng, w=256, h=256):
    """A poster: horizontal black/white stripes, colour bands like the mark's, or
    colour patches, on a white ground."""
    img = np.full((h, w, 3), rng.uniform(0.6, 0.85), np.float32)
    kind = rng.integers(3)
    if kind == 0:  # stripes: the rings' worst confuser
        n = int(rng.integers(6, 24))
        edges = np.linspace(0, h, n + 1).astype(int)
        for k in range(0, n, 2):
            img[edges[k]:edges[k + 1]] = rng.uniform(0.01, 0.05)
    elif kind == 1:  # red over stripes over blue, as the mark's zones
        top = np.asarray(MARKISH[rng.integers(0, 3)], np.float32)
        bot = np.asarray(MARKISH[rng.integers(3, 6)], np.float32)
        a, b = int(h * rng.uniform(0.05, 0.2)), int(h * rng.uniform(0.8, 0.95))
        img[:a] = top
        img[b:] = bot
        n = int(rng.integers(4, 14))
        edges = np.linspace(a, b, n + 1).astype(int)
        for k in range(0, n, 2):
            img[edges[k]:edges[k + 1]] = 0.02
    else:  # patches
        for _ in range(int(rng.integers(3, 9))):
            x0, y0 = rng.integers(0, w - 8), rng.integers(0, h - 8)
            x1, y1 = x0 + rng.integers(8, w // 2), y0 + rng.integers(8, h // 2)
            img[y0:y1, x0:x1] = np.asarray(MARKISH[rng.integers(len(MARKISH))], np.float32)
    return img


WALLS = (plaster, bricks, tiles)
FLOORS = (planks, tiles, plaster)
