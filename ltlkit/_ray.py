"""Ray for the ``ray`` engines (``check_many``, ``data build``, ``generate --batch``): one place
that joins or starts a cluster and runs a function over chunks as Ray tasks.

:func:`run_chunks` yields ``(index, result)`` as each chunk's task finishes (completion order,
not chunk order: the caller assembles by index), with at most two tasks per cluster CPU in
flight. A task whose worker dies is retried ``retries`` times; with ``retry_exceptions`` an
exception raised by the function is retried too. A chunk whose task still fails yields a
:class:`Failed` in place of its result, so the caller decides whether that chunk's items
become error rows or stop the run.

Ray is imported here only, and only when called (``pip install 'ltlkit[distributed]'``).
"""
from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from ltlkit.errors import ConfigError, MissingDependencyError

__all__ = ["Failed", "run_chunks"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Failed:
    """A chunk whose task failed after its tries: the error's ``kind`` (class name), its first
    line (``message``), and ``cause``: the exception the function itself raised, when it did
    (None when the worker died)."""

    kind: str
    message: str
    tries: int
    cause: BaseException | None = None

    def __str__(self) -> str:
        return f"failed after {self.tries} tries ({self.kind}: {self.message})"


def _import_ray(engine_hint: str) -> Any:
    try:
        import ray
    except ImportError:
        raise MissingDependencyError("ray", "distributed", alternative=engine_hint) from None
    return ray


def run_chunks(fn: Callable[..., Any], chunks: Sequence[Any], *shared: Any,
               address: str | None = None, retries: int = 3, retry_exceptions: bool = True,
               runtime_env: dict[str, Any] | None = None,
               alternative: str = "use engine='local'") -> Iterator[tuple[int, Any]]:
    """``fn(chunk, *shared)`` for each chunk as a Ray task (one CPU each); ``(index, result)``
    as tasks finish, ``result`` a :class:`Failed` for a task that failed every try.

    ``address``: the cluster to join (None: the one this process is connected to, else
    ``RAY_ADDRESS``, else a new local one, shut down when the iterator ends). ``shared``
    arguments are put in the object store once. ConfigError when no cluster can be started or
    joined; MissingDependencyError (naming ``alternative``) without Ray."""
    ray = _import_ray(alternative)
    owned = not ray.is_initialized()
    if owned:
        try:
            ray.init(address=address, runtime_env=runtime_env, include_dashboard=False,
                     log_to_driver=False, logging_level=logging.WARNING)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise ConfigError(f"cannot start or join the Ray cluster"
                              f"{'' if address is None else f' at {address}'}: {exc}") from None
    try:
        task = ray.remote(fn).options(num_cpus=1, max_retries=retries,
                                      retry_exceptions=retry_exceptions)
        refs = [ray.put(value) for value in shared]
        window = 2 * max(1, int(ray.cluster_resources().get("CPU", 1)))
        queue = iter(enumerate(chunks))
        pending: dict[Any, int] = {}

        def submit() -> None:
            item = next(queue, None)
            if item is not None:
                pending[task.remote(item[1], *refs)] = item[0]

        for _ in range(window):
            submit()
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                index = pending.pop(ref)
                try:
                    result: Any = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    result = _failed(ray, exc, retries + 1)
                    log.warning("chunk %d: %s", index, result)
                yield index, result
                submit()
    finally:
        if owned:
            ray.shutdown()


def _failed(ray: Any, exc: BaseException, tries: int) -> Failed:
    cause = getattr(exc, "cause", None) if isinstance(exc, ray.exceptions.RayTaskError) \
        else None
    text = str(cause if cause is not None else exc).strip()
    first = text.splitlines()[0] if text else ""
    kind = type(cause if cause is not None else exc).__name__
    return Failed(kind, first, tries, cause if isinstance(cause, Exception) else None)
