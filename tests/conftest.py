"""Shared fixtures. Tests may read ../shared (the project itself never needs it)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # torch threads must not spin on 2 cores

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """../shared, or skip with a clear message where it is absent."""
    if not SHARED.is_dir():
        pytest.skip(f"../shared not found at {SHARED}; reference data unavailable")
    return SHARED


@pytest.fixture(scope="module")
def ray_cluster():
    """A real local Ray cluster of two CPUs, started once per test module that asks for it."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()
