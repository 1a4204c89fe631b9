"""A second, physically based scene renderer for the mark detector (Mitsuba 3).

Independent of ``formation.render``: its own rooms, textures, lights and camera model,
light transport by Mitsuba's path tracer, then a sensor model in numpy. Optional: it
needs the ``pbr`` extra (``pip install formation[pbr]``).

- ``formation.pbr.scene``: random rooms (``random_scene(seed, spec)``), JSON-able.
- ``formation.pbr.render``: ``render(scene, spec, mark_dir) -> (BGR image, truth)``.
- ``formation.pbr.sensor``: distortion, vignetting, auto-exposure, Bayer noise, response.
- ``formation.pbr.textures``: procedural textures.
- ``formation.pbr.cache``: ``formation mark scenes``: frames and ground truth on disk.
"""

from __future__ import annotations

from formation.errors import UserError

#: Mitsuba's CPU variant: the LLVM variants abort with Debian 12's LLVM 14/15 here.
VARIANT = "scalar_rgb"


def require_mitsuba(threads=1):
    """Mitsuba 3 in its scalar RGB variant with `threads` render threads, or a UserError
    that says how to install it."""
    try:
        import drjit as dr
        import mitsuba as mi
    except ImportError:
        raise UserError("the physically based renderer needs Mitsuba 3: pip install formation[pbr]") from None
    if mi.variant() != VARIANT:
        mi.set_variant(VARIANT)
        dr.set_thread_count(int(threads))
    return mi
