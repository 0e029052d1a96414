"""PNG output of the report's figures: a 256-colour palette image.

Charts and error pictures are flat colours, antialiased edges and a colour map; a palette PNG
(octree quantisation, no dithering) holds them in about a quarter of the bytes of matplotlib's
RGBA PNG, off by about 1.4 of 255 per channel on average, so committed reports stay small.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

__all__ = ["save_png", "palette_png"]


def palette_png(data: bytes) -> bytes:
    """A PNG's bytes as a 256-colour palette PNG (alpha dropped onto the white page)."""
    from PIL import Image

    with Image.open(io.BytesIO(data)) as im:
        rgba = im.convert("RGBA")
    page = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
    rgb = Image.alpha_composite(page, rgba).convert("RGB")
    q = rgb.quantize(colors=256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    out = io.BytesIO()
    q.save(out, format="PNG", optimize=True)
    return out.getvalue()


def save_png(fig: Any, path: Path, dpi: int = 100) -> None:
    """Write a matplotlib figure to `path` as a palette PNG."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    path.write_bytes(palette_png(buf.getvalue()))
