"""One small local Ray for the distributed tests (skipped with a reason without Ray)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def local_ray():
    """Yield the ``ray`` module, initialised with 2 CPUs and a 300 MB object store."""
    ray = pytest.importorskip("ray", reason="Ray is an optional extra (pip install 'mlnlite[ray]')")
    if ray.is_initialized():
        ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             object_store_memory=300 * 1024 * 1024)
    yield ray
    ray.shutdown()
