"""The report's palette PNGs: a quarter of the bytes, colours within a few levels."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

from ablations.report.png import palette_png, save_png


def _png(rgba: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(rgba, "RGBA").save(buf, format="PNG")
    return buf.getvalue()


def test_a_flat_figure_keeps_its_colours_exactly():
    img = np.full((40, 60, 4), 255, np.uint8)
    img[10:30, 10:50, :3] = (200, 30, 40)
    img[:5, :, :3] = (0, 0, 255)
    with Image.open(io.BytesIO(palette_png(_png(img)))) as im:
        assert im.mode == "P"
        assert np.array_equal(np.asarray(im.convert("RGB")), img[..., :3])


def test_transparency_lands_on_white():
    img = np.zeros((8, 8, 4), np.uint8)  # fully transparent black
    with Image.open(io.BytesIO(palette_png(_png(img)))) as im:
        assert (np.asarray(im.convert("RGB")) == 255).all()


def test_a_colour_map_is_close_and_smaller(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4, 3))
    yy, xx = np.mgrid[0:1:200j, 0:1:200j]
    ax.imshow(np.sin(6 * xx) * np.cos(4 * yy), cmap="turbo")
    ax.plot([0, 199], [0, 199], color="k")
    raw = io.BytesIO()
    fig.savefig(raw, format="png", dpi=100)
    save_png(fig, tmp_path / "f.png", dpi=100)
    plt.close(fig)
    with Image.open(raw) as a, Image.open(tmp_path / "f.png") as b:
        assert a.size == b.size
        diff = np.abs(np.asarray(a.convert("RGB"), int) - np.asarray(b.convert("RGB"), int))
    assert diff.mean() < 3.0
    assert (tmp_path / "f.png").stat().st_size < 0.6 * len(raw.getvalue())
