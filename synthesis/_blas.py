"""BLAS on one thread while a batched numpy solve runs (the exact smoother's).

The batched solver's products are small (``(B, 2T) @ (2T, 2T)`` in float32, a fraction of a
millisecond each, hundreds per solve). OpenBLAS splits each over its threads; on a machine
whose cores are busy with other work a preempted thread keeps the others spinning at every
product: on the 2-core machine at load 3-5 a solve of 2,000 axis problems took 2-4x the CPU
and wall time of the same solve on one thread, one of 100 problems 18x
(``benchmarks/smooth.py --break-even``). So a solve whose products OpenBLAS would split runs
with BLAS limited to one thread (:func:`one_blas_thread`), through threadpoolctl, imported at
the first such solve (a few ms, once per process). The limit is process-wide: overlapping
solves count themselves in and the last one out restores the setting; BLAS calls of other
threads may meanwhile run on one thread too. Without threadpoolctl nothing changes.
"""
from __future__ import annotations

import contextlib
import logging
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ["one_blas_thread"]

log = logging.getLogger(__name__)

_LOCK = threading.Lock()
_state: dict[str, Any] = {"users": 0, "limiter": None, "controller": None}


def _limit() -> Any:
    """Limit BLAS to one thread now; the limiter to restore it with, or None."""
    if _state["controller"] is None:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - threadpoolctl is a dependency
            log.debug("threadpoolctl not installed: BLAS keeps its threads")
            _state["controller"] = False
            return None
        _state["controller"] = ThreadpoolController().select(user_api="blas")
    if _state["controller"] is False:
        return None
    return _state["controller"].limit(limits=1)


@contextlib.contextmanager
def one_blas_thread(enabled: bool = True) -> Iterator[None]:
    """Within the block, numpy's BLAS runs on one thread (``enabled`` False: a no-op)."""
    if not enabled:
        yield
        return
    with _LOCK:
        if _state["users"] == 0:
            _state["limiter"] = _limit()
        _state["users"] += 1
    try:
        yield
    finally:
        with _LOCK:
            _state["users"] -= 1
            if _state["users"] == 0 and _state["limiter"] is not None:
                _state["limiter"].restore_original_limits()
                _state["limiter"] = None
