"""Figures for docs/mark.md: the texture layout, the top-view geometry, a rendered scene
with detections drawn. Usage: PYTHONPATH=... python bench/bench_mark_figures.py docs/img"""

import math
import sys

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import formation_cpp as fc  # noqa: E402
from formation import render as R  # noqa: E402
from formation.mark.cli import annotate  # noqa: E402

out = sys.argv[1] if len(sys.argv) > 1 else "docs/img"

# 1. Layout: the three designs, zones labelled.
TITLES = {"coded": "coded zigzag (improved, default)", "zigzag": "uniform zigzag (improved)", "triangle": "triangle (paper)"}
fig, axs = plt.subplots(3, 1, figsize=(10, 7.6))
for ax, design in zip(axs, ["coded", "zigzag", "triangle"]):
    spec = fc.MarkSpec(azimuth_design=design)
    tex = fc.mark_texture(spec, 37)
    ax.imshow(tex[:, :, ::-1], extent=(0, 360, 200, 0), aspect="auto", interpolation="nearest")
    z = spec.zones
    y = 0.0
    names = [("top colour", z["top_colour"])] + ([("coarse azimuth", z["coarse_zone"])] if z["coarse_zone"] > 0 else []) + [("guard", z["guard_top"]),
             ("13 rings: start | 8 ID bits + CRC-3 | stop", 13 * z["ring"]), ("guard", z["guard_bottom"]),
             ("fine azimuth", z["fine_zone"]), ("bottom colour", z["bottom_colour"])]
    for name, h in names:
        ax.annotate(name, xy=(362, (y + h / 2) * 200), xycoords="data", fontsize=7, va="center", annotation_clip=False)
        ax.axhline(y * 200, color="y", lw=0.4)
        y += h
    ax.set_xlabel("azimuth [deg] (texture column)")
    ax.set_ylabel("height [mm]")
    ax.set_title(f"mark 37, {TITLES[design]}", fontsize=9)
fig.tight_layout()
fig.savefig(f"{out}/mark_layout.png", dpi=110)
plt.close(fig)

# 2. Top view geometry.
fig, ax = plt.subplots(figsize=(6, 4))
d, beta, r = 1.0, 0.25, 0.25
A = np.array([d * math.cos(beta), d * math.sin(beta)])
t = np.linspace(0, 2 * math.pi, 200)
ax.plot(A[0] + r * np.cos(t), A[1] + r * np.sin(t), "k")
ax.plot(0, 0, "ks")
ax.text(-0.05, -0.08, "camera", fontsize=8)
delta = math.asin(r / d)
for s in (-1, 1):
    ang = beta + s * delta
    L = math.sqrt(d * d - r * r)
    ax.plot([0, L * math.cos(ang)], [0, L * math.sin(ang)], "b--", lw=0.8)
ax.plot([0, A[0]], [0, A[1]], "r-", lw=0.8)
ax.text(A[0] * 0.5, A[1] * 0.5 + 0.03, "axis ray, bearing = mean of the limb angles", color="r", fontsize=7)
theta = beta + 0.12
ux, uy = math.cos(theta), math.sin(theta)
proj = ux * A[0] + uy * A[1]
rho = proj - math.sqrt(r * r - (d * d - proj * proj))
P = np.array([rho * ux, rho * uy])
ax.plot([0, P[0]], [0, P[1]], "g-", lw=0.8)
ax.plot([A[0], P[0]], [A[1], P[1]], "g:", lw=0.8)
ax.text(P[0] - 0.25, P[1] + 0.06, "column ray: range rho, surface angle psi", color="g", fontsize=7)
ax.text(A[0] + 0.02, A[1] - 0.04, "mark axis", fontsize=7)
ax.text(0.35, -0.1, "limb tangents: sin(delta) = r / d", color="b", fontsize=7)
ax.set_aspect("equal")
ax.set_xlim(-0.15, 1.35)
ax.set_ylim(-0.2, 0.65)
ax.axis("off")
fig.tight_layout()
fig.savefig(f"{out}/mark_geometry.png", dpi=110)
plt.close(fig)

# 3. Why the coded zigzag cannot flip: for every shift of the pattern, the smallest spread
# (std over a +-45 deg window of columns, any azimuth) of true minus shifted pattern. A
# constant vertical offset of the edge does not change the spread, so only shifts with a
# spread near 0 can be confused; the uniform zigzag has them at every 45 deg.
a = np.radians(np.arange(0, 360, 1.0))
psi = np.radians(np.linspace(-45, 45, 19))
fig, ax = plt.subplots(figsize=(7, 2.8))
for design, colour in (("coded", "tab:purple"), ("zigzag", "tab:blue")):
    sp = fc.MarkSpec(azimuth_design=design)
    F = np.array([[sp.fine_fraction(x + p) for p in psi] for x in a])
    shifts = np.arange(1, 360)
    spread = [np.std(F - np.roll(F, -k, axis=0), axis=1).min() for k in shifts]
    ax.plot(shifts, spread, color=colour, lw=1, label=TITLES[design])
ax.axvspan(0, 7, color="0.9")
ax.axvspan(353, 360, color="0.9")
ax.set_xlabel("shift of the pattern [deg]")
ax.set_ylabel("worst spread [zone]")
ax.set_xlim(0, 360)
ax.legend(fontsize=7, loc="upper center")
fig.tight_layout()
fig.savefig(f"{out}/mark_coded_shift.png", dpi=110)
plt.close(fig)

# 4. A rendered scene with detections.
spec = fc.MarkSpec()
rng = np.random.default_rng(21)
sc = R.random_scene(rng, spec, n_robots=0)
sc.robots = [R.place_robot(sc, 12, 1.3, 0.28, 1.0), R.place_robot(sc, 87, 2.4, -0.05, 3.5),
             R.place_robot(sc, 200, 3.6, -0.33, 5.5)]
img, truth = R.render(sc, spec)
det = fc.MarkDetector(sc.camera.to_fc(), spec)
cv2.imwrite(f"{out}/mark_scene.png", annotate(img, det.detect(img)))
print("figures written to", out)
