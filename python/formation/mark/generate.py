"""Printable identity marks: the texture PNG, a true-scale PDF and the JSON sidecar.

The texture comes from the C++ core (``formation_cpp.mark_texture``), so the detector
and the print can never disagree about the layout. The PDF draws the strip at true
scale (matplotlib figure sizes are inches, so 1 mm of print is 1/25.4 in), split over as
many landscape pages as needed, with cut guides, glue flaps and the ID in small print.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

PAPERS_MM = {"a4": (297.0, 210.0), "letter": (279.4, 215.9)}  # landscape width, height
MARGIN_MM = 12.0  # keeps clear of printers' unprintable border
OVERLAP_MM = 12.0  # glue flap


def make_spec(radius_m=0.10, height_m=0.20, base_height_m=0.30, design="coded", fine_periods=8,
              px_per_mm=4.0):
    """A MarkSpec with the texture size that gives `px_per_mm` on the print."""
    import formation_cpp as fc

    if not (radius_m > 0 and height_m > 0 and px_per_mm > 0):
        raise ValueError("radius_m, height_m and px_per_mm must be > 0")
    w = int(round(2 * math.pi * radius_m * 1000 * px_per_mm))
    h = int(round(height_m * 1000 * px_per_mm))
    return fc.MarkSpec(radius_m=radius_m, height_m=height_m, base_height_m=base_height_m,
                       texture_width_px=w, texture_height_px=h, azimuth_design=design,
                       fine_periods=fine_periods)


def sidecar(spec, mark_id):
    """The JSON sidecar as a dict (CONVENTIONS.md: id, radius_m, height_m, base_height_m,
    texture_width_px, texture_height_px, plus the layout the detector needs)."""
    import formation_cpp as fc

    return {
        "id": int(mark_id),
        "radius_m": spec.radius_m,
        "height_m": spec.height_m,
        "base_height_m": spec.base_height_m,
        "texture_width_px": spec.texture_width_px,
        "texture_height_px": spec.texture_height_px,
        "azimuth_design": spec.azimuth_design,
        "fine_periods": spec.fine_periods,
        "edge_margin": spec.edge_margin,
        "zones": {k: v for k, v in spec.zones.items() if k != "rings"},
        "rings": fc.mark_rings(int(mark_id)),
        "top_bgr": list(spec.top_bgr),
        "bottom_bgr": list(spec.bottom_bgr),
        "code": {"data_bits": 8, "crc": "CRC-3 x^3+x+1 over the 8 ID bits, MSB first",
                 "mask": "0x555 over the 11 code bits", "framing": "black start and stop rings"},
        "texture": "column u sees azimuth 2*pi*(u+0.5)/W counter-clockwise from the robot's +x; row 0 on top",
        "mounting": "wrap counter-clockwise seen from above, print outward; the seam faces the robot's forward (+x)",
    }


def write_png(path, texture):
    import cv2

    if not cv2.imwrite(path, texture):
        raise OSError(f"{path}: cannot write")


def write_pdf(path, spec, mark_id, texture, paper="a4"):
    """True-scale PDF of the wrap, split over landscape pages of `paper`."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages

    page_w, page_h = PAPERS_MM[paper]
    circ_mm = 2 * math.pi * spec.radius_m * 1000
    h_mm = spec.height_m * 1000
    if h_mm > page_h - 2 * MARGIN_MM - 24:  # too tall for landscape: portrait pages
        page_w, page_h = page_h, page_w
    if h_mm > page_h - 2 * MARGIN_MM - 24:
        raise ValueError(f"height_m {spec.height_m}: taller than a {paper} page allows")
    usable = page_w - 2 * MARGIN_MM - OVERLAP_MM
    n_pages = max(1, math.ceil(circ_mm / usable))
    seg_mm = circ_mm / n_pages
    W = texture.shape[1]
    rgb = texture[:, :, ::-1]
    with PdfPages(path) as pdf:
        for p in range(n_pages):
            fig = plt.figure(figsize=(page_w / 25.4, page_h / 25.4))
            ax = fig.add_axes([0, 0, 1, 1])
            ax.set_xlim(0, page_w)
            ax.set_ylim(0, page_h)
            ax.axis("off")
            x0 = MARGIN_MM
            y0 = (page_h - h_mm) / 2
            u0, u1 = int(round(W * p / n_pages)), int(round(W * (p + 1) / n_pages))
            seg = (u1 - u0) / W * circ_mm
            ax.imshow(rgb[:, u0:u1], extent=(x0, x0 + seg, y0, y0 + h_mm), interpolation="nearest", aspect="auto")
            # Glue flap after the segment.
            flap = plt.Rectangle((x0 + seg, y0), OVERLAP_MM, h_mm, facecolor="#eeeeee", edgecolor="none")
            ax.add_patch(flap)
            nxt = "page 1, start" if p == n_pages - 1 else f"page {p + 2}"
            ax.text(x0 + seg + OVERLAP_MM / 2, y0 + h_mm / 2, f"glue: {nxt} overlaps here", rotation=90,
                    ha="center", va="center", fontsize=6, color="#555555")
            # Cut guides: dashed outline and corner marks outside it.
            xa, xb, ya, yb = x0, x0 + seg + OVERLAP_MM, y0, y0 + h_mm
            ax.plot([xa, xb, xb, xa, xa], [ya, ya, yb, yb, ya], ls=(0, (3, 2)), lw=0.3, color="k")
            for (cx, cy) in ((xa, ya), (xb, ya), (xa, yb), (xb, yb)):
                ax.plot([cx - 6 if cx == xa else cx + 1, cx - 1 if cx == xa else cx + 6], [cy, cy], lw=0.3, color="k")
                ax.plot([cx, cx], [cy - 6 if cy == ya else cy + 1, cy - 1 if cy == ya else cy + 6], lw=0.3, color="k")
            ax.plot([x0 + seg] * 2, [ya - 4, yb + 4], lw=0.3, color="#888888", ls=":")
            # A 50 mm scale bar to check the print was not scaled.
            ax.plot([x0, x0 + 50], [y0 - 9, y0 - 9], lw=0.8, color="k")
            ax.text(x0 + 25, y0 - 12, "50 mm: print at 100 % (no fit-to-page)", ha="center", va="top", fontsize=5)
            ax.text(x0, yb + 4, f"formation mark id {mark_id}  r = {spec.radius_m * 1000:.0f} mm  H = {h_mm:.0f} mm  "
                    f"base {spec.base_height_m * 1000:.0f} mm  ({spec.azimuth_design})  page {p + 1}/{n_pages}",
                    fontsize=5, va="bottom")
            ax.text(x0, yb + 9, "wrap counter-clockwise seen from above, print outward; the seam (start of page 1) "
                    "faces the robot's forward (+x); glue each flap under the next piece", fontsize=5, va="bottom")
            pdf.savefig(fig)
            plt.close(fig)


def generate(mark_id, out_dir, spec=None, paper="a4", **spec_kw):
    """Writes mark_N.png, mark_N.pdf and mark_N.json into out_dir; returns the paths."""
    import formation_cpp as fc

    spec = spec or make_spec(**spec_kw)
    if not (0 <= int(mark_id) <= fc.MarkSpec.max_id):
        raise ValueError(f"id: must be 0..{fc.MarkSpec.max_id}, got {mark_id}")
    os.makedirs(out_dir, exist_ok=True)
    tex = fc.mark_texture(spec, int(mark_id))
    png = os.path.join(out_dir, f"mark_{mark_id}.png")
    pdf = os.path.join(out_dir, f"mark_{mark_id}.pdf")
    js = os.path.join(out_dir, f"mark_{mark_id}.json")
    write_png(png, tex)
    write_pdf(pdf, spec, mark_id, tex, paper)
    with open(js, "w") as f:
        json.dump(sidecar(spec, mark_id), f, indent=2)
        f.write("\n")
    return png, pdf, js


def spec_from_sidecar(path):
    """MarkSpec from a sidecar (through the C++ reader, which validates it)."""
    import formation_cpp as fc

    return fc.MarkSpec.from_json(path)


def texture_column_azimuth(u, width):
    """[rad] azimuth seen at texture column u (CONVENTIONS.md)."""
    return 2 * math.pi * (np.asarray(u) + 0.5) / width
