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
