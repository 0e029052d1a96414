from __future__ import annotations

import torch

from recon.rays import RayBank, RayBatch


def _bank(n: int = 5) -> RayBank:
    z = torch.zeros(n, 3)
    idx = torch.arange(n, dtype=torch.float32)
    return RayBank(RayBatch(z, z + 1, idx, idx + 1, z, None))


def test_uniform_sampling_draws_rows_and_reports_their_index():
    bank = _bank()
    batch = bank.sample(64, torch.Generator().manual_seed(0))
    assert len(batch) == 64 and batch.index is not None
    torch.testing.assert_close(batch.near, batch.index.float())  # row i has near = i
    assert set(batch.index.tolist()) == set(range(5))


def test_error_guided_sampling_follows_the_recorded_errors():
    bank = _bank()
    # only ray 3 has an error left (the others clamp to 1e-4): all error draws pick it
    bank.update_errors(torch.arange(5), torch.tensor([0.0, 0.0, 0.0, 2.0, 0.0]))
    assert bank.errors[3] == 2.0 and bank.errors[0] == 1e-4
    batch = bank.sample(40, torch.Generator().manual_seed(1), error_frac=1.0)
    assert (batch.index == 3).float().mean() > 0.99
    half = bank.sample(40, torch.Generator().manual_seed(1), error_frac=0.5)
    assert (half.index[20:] == 3).all()  # the error-drawn half comes last


def _twins():
    """One dataset twice: 8-bit images (read from disk) and the same values as floats."""
    import dataclasses

    import numpy as np
    from test_data_formats import make_dataset

    from data.dataset import to_float

    ds = make_dataset(4)
    ds.images = np.random.default_rng(1).integers(0, 256, ds.images.shape, dtype=np.uint8)
    return dataclasses.replace(ds, images=to_float(ds.images)), ds


def test_pixel_rays_are_the_precomputed_rays():
    """The 8-bit store (rows, rays made per batch) against the float one (every ray stored):
    the same rows, rays to float32 round-off, the same colours, masks and prior."""
    import numpy as np

    from recon.fields import Frame
    from recon.rays import PixelRays

    floats, bytes_ = _twins()
    frame = Frame.from_bbox(floats.bbox, 0.05)
    h, w = floats.hw
    prior = {2: np.where(np.arange(h * w).reshape(h, w) % 3 == 0, 2.5, np.nan)}
    a = RayBank.from_dataset(floats, [1, 2, 3], frame, "cpu", prior)
    b = RayBank.from_dataset(bytes_, [1, 2, 3], frame, "cpu", prior)
    assert isinstance(b.rays, PixelRays) and isinstance(a.rays, RayBatch)
    assert 0 < len(a) == len(b) < 3 * h * w  # some rays miss the box and are left out
    x, y = (
        a.sample(300, torch.Generator().manual_seed(0)),
        b.sample(300, torch.Generator().manual_seed(0)),
    )
    assert torch.equal(x.index, y.index)
    for k in ("origins", "dirs", "near", "far"):
        torch.testing.assert_close(getattr(x, k), getattr(y, k), atol=2e-6, rtol=1e-6)
    assert torch.equal(x.rgb, y.rgb) and torch.equal(x.mask, y.mask)
    torch.testing.assert_close(x.prior_t, y.prior_t, equal_nan=True, atol=0, rtol=0)
    assert torch.isfinite(y.prior_t).any() and torch.isnan(y.prior_t).any()


def test_error_rows_beyond_the_multinomial_limit(monkeypatch):
    """Above torch.multinomial's 2^24 categories rows come from the inverse CDF: the same law."""
    import recon.rays as rays

    monkeypatch.setattr(rays, "MULTINOMIAL_MAX", 3)
    weights = torch.tensor([0.0, 0.0, 5.0, 0.0, 1.0])
    rows = rays._weighted_rows(weights, 6000, torch.Generator().manual_seed(0))
    assert set(rows.tolist()) == {2, 4}
    assert abs((rows == 2).float().mean().item() - 5 / 6) < 0.02
