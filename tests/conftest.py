"""Fixtures shared by several test modules."""

from __future__ import annotations

import importlib.util
import os

import pytest


@pytest.fixture(scope="session")
def ray_instance():
    """A local Ray instance for the Ray backend's tests (2 CPUs, no dashboard), started once
    and shut down at the end of the session; needs the ``distributed`` extra. Under CI
    (``CI`` set, as ``.ci/run`` does) a missing Ray fails the Ray tests instead of skipping
    them: CI installs the extra, so they must run there."""
    if os.environ.get("CI") and importlib.util.find_spec("ray") is None:
        pytest.fail(
            "CI: Ray is not installed (the distributed extra: pip install -e "
            '".[distributed]" -c constraints.txt), so the Ray tests cannot run'
        )
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        yield ray
    finally:
        ray.shutdown()
