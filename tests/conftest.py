from __future__ import annotations

import pytest
import torch


def pytest_collection_modifyitems(config, items):
    # `gpu` tests run only where CUDA is really there: call is_available(), don't test the function.
    if torch.cuda.is_available():
        return
    skip = pytest.mark.skip(reason="needs CUDA (torch.cuda.is_available() is False)")
    for item in items:
        if "gpu" in item.keywords:
            item.add_marker(skip)
