from __future__ import annotations

import os

import pytest
import torch

SCANS = ("stanford_bunny/bun_zipper.ply", "stanford_bunny/bun_zipper_res2.ply")


def _scans_found() -> bool:
    from synthetic.meshsdf import resolve_data_path

    try:
        for s in SCANS:
            resolve_data_path(s)
    except ValueError:
        return False
    return True


def pytest_configure(config):
    # The compiled kernels load once per process from the cache the set-up built them in, before
    # any test points SURFBENCH_CACHE at a temporary folder (which would build them again there).
    import kernels

    kernels.load("hashgrid")
    # Local workers start from a fork server here (ablations.run.executors.worker_start_method): the
    # suite's runs barely train, and a spawned worker's imports were most of their time. The
    # spawn default is tested by tests/test_ablations_runner.py, which unsets it.
    import multiprocessing as mp

    if "forkserver" in mp.get_all_start_methods():
        os.environ.setdefault("SURFBENCH_WORKER_START", "forkserver")
    # Under pytest-xdist (scripts/test.sh runs `-n auto`) each worker process gets its share of
    # the cores for torch's intra-op pool, so that the workers' pools do not oversubscribe them.
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    if workers > 1:
        from ablations.run.executors import threads_per_worker

        torch.set_num_threads(threads_per_worker(workers))


def pytest_collection_modifyitems(config, items):
    # `gpu` tests run only where CUDA is really there: call is_available(), don't test the function.
    if not torch.cuda.is_available():
        skip = pytest.mark.skip(reason="needs CUDA (torch.cuda.is_available() is False)")
        for item in items:
            if "gpu" in item.keywords:
                item.add_marker(skip)
    # `scan` tests (and every bundled-scene case of the mesh-backed bunny) need the real scan:
    # a checkout without ../shared/data beside it skips them with the reason, never fails them.
    if not _scans_found():
        from synthetic.meshsdf import data_roots

        roots = ", ".join(str(r) for r in data_roots())
        skip = pytest.mark.skip(reason=f"needs {SCANS[0]} under a data root ({roots})")
        for item in items:
            if "scan" in item.keywords or item.name.endswith("[bunny]"):
                item.add_marker(skip)


@pytest.fixture(scope="module")
def tiny_sphere():
    """A 24 x 24, 12-view render of the sanity sphere (recon training and MegaSurf tests)."""
    import synthetic

    scene = synthetic.load_scene(
        "sphere",
        {"image.width": 24, "image.height": 24, "cameras.views": 12, "cameras.test_views": 2,
         "gt.mesh_resolution": 64},
    )  # fmt: skip
    return synthetic.render(scene)
