"""A seeded room around the region the robots drive in: floor, walls, ceiling, clutter,
posters, lights.

The room is what a camera sees behind the marks: a chequered floor in two greys, four
walls in the colours of formation.render's rooms, boxes and bins along the walls, and
posters with stripes and patches in colours close to the mark's bands (red and blue), so
that the detector meets the distractors it meets in the evaluation. Everything is placed
from one seed; clutter keeps ``KEEP_OUT`` clear of the driving region, so the physics of
a run never depends on the room except at its walls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: [m] clutter stays this far from the region the robots drive in
KEEP_OUT = 0.8
#: [m] wall height and thickness
WALL_HEIGHT = 2.6
WALL_THICKNESS = 0.1
#: [m] side of a floor tile
FLOOR_TILE = 0.5
#: [m] the floor plane's render grid
FLOOR_GRID = 1.0
#: wall colours, RGB 0-1 (formation.render's, from BGR)
WALL_RGB = ((0.80, 0.78, 0.75), (0.78, 0.73, 0.67), (0.71, 0.76, 0.78), (0.75, 0.75, 0.73))
#: poster palette, RGB 0-255: the mark's red and blue bands, near misses, black, white
POSTER_RGB = ((150, 25, 25), (15, 50, 150), (170, 60, 40), (40, 70, 160), (20, 20, 20), (235, 235, 235),
              (200, 180, 60), (60, 140, 70))


@dataclass
class Room:
    """The room's extent [m]: walls at x0, x1, y0, y1 (inner faces)."""

    x0: float
    x1: float
    y0: float
    y1: float

    @property
    def centre(self):
        return 0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1)

    @property
    def extent(self) -> float:
        """[m] half the diagonal"""
        return 0.5 * math.hypot(self.x1 - self.x0, self.y1 - self.y0)


def _png(img_rgb: np.ndarray) -> bytes:
    import cv2  # noqa: PLC0415

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(img_rgb[..., ::-1]))
    if not ok:
        raise RuntimeError("cannot encode a room texture as PNG")
    return buf.tobytes()


def poster_image(rng: np.random.Generator, size=(128, 96)) -> np.ndarray:
    """RGB uint8: horizontal or vertical stripes, or rectangular patches, from POSTER_RGB."""
    w, h = size
    pal = np.array(POSTER_RGB, np.uint8)
    kind = rng.integers(3)
    if kind < 2:   # stripes
        n = int(rng.integers(3, 10))
        cols = pal[rng.integers(len(pal), size=n)]
        idx = (np.arange(h if kind == 0 else w) * n) // (h if kind == 0 else w)
        band = cols[idx]
        return np.repeat(band[:, None], w, 1) if kind == 0 else np.repeat(band[None], h, 0)
    img = np.empty((h, w, 3), np.uint8)
    img[:] = pal[rng.integers(len(pal))]
    for _ in range(int(rng.integers(2, 7))):
        x0, y0 = int(rng.integers(0, w - 8)), int(rng.integers(0, h - 8))
        img[y0:y0 + int(rng.integers(8, h)), x0:x0 + int(rng.integers(8, w))] = pal[rng.integers(len(pal))]
    return img


def room_for(x_lo, x_hi, y_lo, y_hi, margin: float) -> Room:
    """The room whose walls stand ``margin`` beyond the driving region."""
    return Room(x_lo - margin, x_hi + margin, y_lo - margin, y_hi + margin)


def _clutter_spot(rng, room: Room, keep, half: float):
    """A centre in the band between the driving region ``keep`` and the walls, or None."""
    for _ in range(200):
        x = rng.uniform(room.x0 + half, room.x1 - half)
        y = rng.uniform(room.y0 + half, room.y1 - half)
        if not (keep[0] - half < x < keep[1] + half and keep[2] - half < y < keep[3] + half):
            return x, y
    return None


def room_xml(room: Room, keep, rng: np.random.Generator, clutter: int, posters: int):
    """(asset xml, worldbody xml, assets {file: bytes}) of the room. ``keep``: the region
    (x_lo, x_hi, y_lo, y_hi) [m] that clutter keeps KEEP_OUT away from."""
    keep = (keep[0] - KEEP_OUT, keep[1] + KEEP_OUT, keep[2] - KEEP_OUT, keep[3] + KEEP_OUT)
    cx, cy = room.centre
    hx, hy = 0.5 * (room.x1 - room.x0), 0.5 * (room.y1 - room.y0)
    g1, g2 = rng.uniform(0.42, 0.55), rng.uniform(0.32, 0.42)
    assets = [f'<texture name="floor" type="2d" builtin="checker" width="64" height="64" '
              f'rgb1="{g1:.3f} {g1 + 0.02:.3f} {g1 + 0.04:.3f}" rgb2="{g2:.3f} {g2 + 0.02:.3f} {g2 + 0.04:.3f}"/>',
              f'<material name="floor" texture="floor" texrepeat="{hx / FLOOR_TILE:.4g} {hy / FLOOR_TILE:.4g}" '
              'specular="0" shininess="0"/>']
    files: dict[str, bytes] = {}
    # the floor: frictionless and condim 1, so that each contact takes the robot part's own
    # friction (MuJoCo combines them by the maximum): tyres grip, casters glide
    # (a plane's third size is its render grid: 0.1 m cells cost a quarter of the frame
    # time on a software rasteriser, 1 m cells light it as well)
    body = [f'<geom name="floor" type="plane" size="{hx + 1:.4g} {hy + 1:.4g} {FLOOR_GRID}" '
            f'pos="{cx:.6g} {cy:.6g} 0" '
            'material="floor" friction="0 0 0" condim="1"/>']
    walls = [((cx, room.y1 + WALL_THICKNESS / 2), (hx + WALL_THICKNESS, WALL_THICKNESS / 2)),
             ((cx, room.y0 - WALL_THICKNESS / 2), (hx + WALL_THICKNESS, WALL_THICKNESS / 2)),
             ((room.x1 + WALL_THICKNESS / 2, cy), (WALL_THICKNESS / 2, hy)),
             ((room.x0 - WALL_THICKNESS / 2, cy), (WALL_THICKNESS / 2, hy))]
    body.append(f'<geom name="ceiling" type="box" size="{hx + WALL_THICKNESS:.4g} {hy + WALL_THICKNESS:.4g} 0.02" '
                f'pos="{cx:.6g} {cy:.6g} {WALL_HEIGHT + 0.02}" rgba="0.85 0.85 0.85 1" contype="0" conaffinity="0"/>')
    order = rng.permutation(len(WALL_RGB))
    for k, ((x, y), (sx, sy)) in enumerate(walls):
        rgb = WALL_RGB[order[k]]
        body.append(f'<geom name="wall{k}" type="box" size="{sx:.4g} {sy:.4g} {WALL_HEIGHT / 2}" '
                    f'pos="{x:.6g} {y:.6g} {WALL_HEIGHT / 2}" rgba="{rgb[0]} {rgb[1]} {rgb[2]} 1" friction="0.3"/>')
    for k in range(posters):
        name = f"poster{k}"
        files[f"{name}.png"] = _png(poster_image(rng))
        assets += [f'<texture name="{name}" type="2d" file="{name}.png"/>',
                   f'<material name="{name}" texture="{name}" specular="0" shininess="0"/>']
        wall = int(rng.integers(4))
        w, h = rng.uniform(0.4, 1.2), rng.uniform(0.3, 0.9)
        z = rng.uniform(0.2 + h / 2, 1.8)
        if wall < 2:    # on a wall along x: the poster faces -+y
            x = rng.uniform(room.x0 + w, room.x1 - w)
            y = room.y1 - 0.006 if wall == 0 else room.y0 + 0.006
            axes = "1 0 0 0 0 1" if wall == 1 else "-1 0 0 0 0 1"
        else:
            y = rng.uniform(room.y0 + w, room.y1 - w)
            x = room.x1 - 0.006 if wall == 2 else room.x0 + 0.006
            axes = "0 1 0 0 0 1" if wall == 3 else "0 -1 0 0 0 1"
        # a box is textured per face; a thin one shows the image on its broad faces
        body.append(f'<geom name="{name}" type="box" size="{w / 2:.4g} {h / 2:.4g} 0.004" '
                    f'pos="{x:.6g} {y:.6g} {z:.4g}" '
                    f'xyaxes="{axes}" material="{name}" contype="0" conaffinity="0"/>')
    for k in range(clutter):
        rgb = rng.uniform(0.15, 0.85, 3)
        if rng.random() < 0.6:   # a box, turned
            sx, sy, sz = rng.uniform(0.1, 0.4, 2).tolist() + [rng.uniform(0.1, 0.5)]
            spot = _clutter_spot(rng, room, keep, math.hypot(sx, sy))
            if spot is None:
                continue
            yaw = rng.uniform(0, math.pi)
            body.append(f'<geom name="clutter{k}" type="box" size="{sx:.3g} {sy:.3g} {sz:.3g}" '
                        f'pos="{spot[0]:.5g} {spot[1]:.5g} {sz:.3g}" euler="0 0 {yaw:.4g}" '
                        f'rgba="{rgb[0]:.3f} {rgb[1]:.3f} {rgb[2]:.3f} 1" friction="0.5"/>')
        else:                    # a bin
            rr, hz = rng.uniform(0.12, 0.3), rng.uniform(0.2, 0.45)
            spot = _clutter_spot(rng, room, keep, rr)
            if spot is None:
                continue
            body.append(f'<geom name="clutter{k}" type="cylinder" size="{rr:.3g} {hz:.3g}" '
                        f'pos="{spot[0]:.5g} {spot[1]:.5g} {hz:.3g}" rgba="{rgb[0]:.3f} {rgb[1]:.3f} {rgb[2]:.3f} 1" '
                        'friction="0.5"/>')
    # a ceiling light from the sun's side plus a weaker fill from the other; no shadows
    # (shadows cost about 4 x the frame time on a software renderer)
    sx, sy = math.cos(rng.uniform(0, 2 * math.pi)), math.sin(rng.uniform(0, 2 * math.pi))
    body += [f'<light name="sun" directional="true" castshadow="false" pos="{cx:.5g} {cy:.5g} 6" '
             f'dir="{0.35 * sx:.3f} {0.35 * sy:.3f} -1" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>',
             f'<light name="fill" directional="true" castshadow="false" pos="{cx:.5g} {cy:.5g} 6" '
             f'dir="{-0.5 * sx:.3f} {-0.5 * sy:.3f} -1" diffuse="0.2 0.2 0.2" specular="0 0 0"/>']
    return "".join(assets), "".join(body), files
