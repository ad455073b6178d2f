"""Training across processes: torch.distributed (gloo, on CPU) and DistributedDataParallel.

:func:`launch` starts ``nproc`` processes the way ``torchrun`` does (``spawn``, each with
``RANK``, ``LOCAL_RANK``, ``WORLD_SIZE``, ``MASTER_ADDR``, ``MASTER_PORT`` set and a gloo process
group) and runs a function in each; a process already started by ``torchrun`` joins its group
with :func:`init_from_env`. Inside, the :class:`~ltlkit.neural.training.trainer.Trainer` sees
an initialized group (:func:`world_size` > 1) and then, per optimizer step:

- every rank draws the same batch (same seed, same shuffle) and takes its own slice of the
  rows (:func:`shard`: sizes differ by at most one row; a batch smaller than the world goes
  whole to every rank);
- the pathway's modules run wrapped in ``DistributedDataParallel`` (:func:`wrap`,
  :func:`swapped`), whose gradient all-reduce weighs each slice by its share of the rows (a
  communication hook), so the averaged gradient is the whole batch's and the weights stay the
  same on every rank;
- the logged train metrics are averaged over the ranks, weighted the same way
  (:func:`weighted` per step, :func:`mean_logs` once per epoch: one collective an epoch, not
  one a step).

What a step costs beyond the slice's own forward and backward (see docs/distributed.md): one
all-reduce of the gradients, in one bucket (:func:`wrap` sizes the bucket to the module: a
single gloo collective a step; with two cores there is no spare core for overlapping several
buckets with the backward pass), written into the gradients in place
(``gradient_as_bucket_view``, ``batched_grad_copy``), and no broadcast of buffers at each
forward (ltlkit's models hold only constant buffers; a module with batch norm keeps the
broadcast).

With a loss that is a mean over rows, N processes train the model one process trains, up to
float rounding (dropout draws differ: compare with dropout off). A pathway whose
``train_batch`` calls its model's methods other than ``forward`` (the adversarial pathway's
``train_step``) cannot run under DDP; :func:`wrap` cannot tell, the CLI refuses it.
"""
from __future__ import annotations

import contextlib
import datetime
import json
import math
import os
import socket
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import torch
import torch.distributed as dist
import torch.multiprocessing as mp
from torch import nn

from ltlkit.errors import ConfigError, InternalError, LtlkitError

__all__ = ["init_from_env", "launch", "mean_logs", "rank", "shard", "swapped", "weighted",
           "world_size", "wrap"]

_TIMEOUT = datetime.timedelta(minutes=10)  # a collective waiting longer: a rank has died


def world_size() -> int:
    """Processes in the group (1 when torch.distributed is not initialized)."""
    return dist.get_world_size() if dist.is_available() and dist.is_initialized() else 1


def rank() -> int:
    """This process's rank (0 when torch.distributed is not initialized)."""
    return dist.get_rank() if dist.is_available() and dist.is_initialized() else 0


def init_from_env() -> bool:
    """Join the gloo group that ``torchrun`` (or :func:`launch`) described in the environment;
    False when the environment describes none (a single process)."""
    if int(os.environ.get("WORLD_SIZE", "1")) <= 1:
        return False
    if not dist.is_initialized():
        dist.init_process_group("gloo", init_method="env://", timeout=_TIMEOUT)
    return True


def shard(batch: dict[str, Any]) -> dict[str, Any]:
    """This rank's slice of the rows of ``batch`` (tensors whose first dimension is the
    batch's; slice sizes differ by at most one row, weighed by rows in the gradient and log
    averages); the whole batch when it has fewer rows than the world has ranks."""
    n, r = world_size(), rank()
    sizes = {v.shape[0] for v in batch.values() if isinstance(v, torch.Tensor) and v.ndim}
    _SLICE.weight = 1.0
    if n == 1 or not sizes:
        return batch
    B = max(sizes)
    if B < n:
        return batch
    lo, hi = r * B // n, (r + 1) * B // n
    _SLICE.weight = (hi - lo) * n / B  # read by the all-reduce hook and mean_logs
    return {k: v[lo:hi] if isinstance(v, torch.Tensor) and v.ndim and v.shape[0] == B else v
            for k, v in batch.items()}


class _SliceWeight:
    """This rank's share of the current batch's rows times the world size (1.0 for equal
    slices or a whole batch): the weight of its gradient and logs in the rank average."""

    weight = 1.0


_SLICE = _SliceWeight()


def _weighted_allreduce(state: _SliceWeight, bucket):  # type: ignore[no-untyped-def]
    # no annotations on bucket and return: DDP compares them with dist.GradBucket and
    # Future[Tensor] as objects, and this module's annotations are strings
    """DDP communication hook: sum over the ranks of ``weight / N`` times each rank's gradient,
    i.e. the gradient of the whole batch's mean loss when slices differ in size."""
    buf = bucket.buffer()
    buf.mul_(state.weight / world_size())
    return dist.all_reduce(buf, async_op=True).get_future().then(lambda f: f.value()[0])


def wrap(modules: dict[str, nn.Module]) -> dict[str, nn.Module]:
    """DistributedDataParallel wrappers of the modules that have trainable parameters: one
    gradient bucket each (the module's size), gradients as views of it, buffers broadcast at
    each forward only for a module with batch norm (see the module docstring)."""
    from torch.nn.parallel import DistributedDataParallel

    wrappers: dict[str, nn.Module] = {}
    for name, m in modules.items():
        trainable = [p for p in m.parameters() if p.requires_grad]
        if trainable:
            mib = sum(p.numel() * p.element_size() for p in trainable) / 2**20
            batch_norm = any(isinstance(x, nn.modules.batchnorm._BatchNorm) for x in m.modules())
            ddp = DistributedDataParallel(
                m, find_unused_parameters=True,  # a pathway may leave a module out of a step
                bucket_cap_mb=math.ceil(mib) + 1, gradient_as_bucket_view=True,
                batched_grad_copy=True, forward_sync_buffers=batch_norm)
            ddp.register_comm_hook(_SLICE, _weighted_allreduce)
            wrappers[name] = ddp
    return wrappers


@contextlib.contextmanager
def swapped(owner: Any, wrappers: dict[str, nn.Module]) -> Iterator[None]:
    """While inside, every attribute of ``owner`` (a pathway) that holds a wrapped module holds
    its DDP wrapper instead, so the pathway's forward passes go through DDP."""
    changed = []
    for attr, value in list(vars(owner).items()):
        for wrapper in wrappers.values():
            if value is getattr(wrapper, "module", None):
                changed.append((attr, value))
                setattr(owner, attr, wrapper)
    try:
        yield
    finally:
        for attr, value in changed:
            setattr(owner, attr, value)


def weighted(logs: dict[str, float]) -> dict[str, float]:
    """One step's logged values times this rank's weight (its share of the batch's rows times
    the world size, :func:`shard`): summed over the steps, then over the ranks by
    :func:`mean_logs` ``(weigh=False)``, they give the whole batches' means."""
    w = _SLICE.weight
    return logs if w == 1.0 else {k: float(v) * w for k, v in logs.items()}


def mean_logs(logs: dict[str, float], *, weigh: bool = True) -> dict[str, float]:
    """The logged values averaged over the ranks (the same keys on every rank), each rank
    weighted by its share of the batch's rows (:func:`shard`; ``weigh=False``: the values are
    already :func:`weighted`). One collective."""
    if world_size() == 1 or not logs:
        return logs
    keys = list(logs)  # the same order on every rank (the same code logged them)
    w = _SLICE.weight if weigh else 1.0
    values = torch.tensor([float(logs[k]) * w for k in keys], dtype=torch.float64)
    dist.all_reduce(values)
    return {k: float(v) / world_size() for k, v in zip(keys, values.tolist(), strict=True)}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _entry(r: int, fn: Callable[[int], Any], nproc: int, port: int, folder: str) -> None:
    os.environ.update(RANK=str(r), LOCAL_RANK=str(r), WORLD_SIZE=str(nproc),
                      MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    out = Path(folder) / f"rank{r}.json"
    try:
        init_from_env()
        result = fn(r)
        doc: dict[str, Any] = {"result": result if r == 0 else None}
    except LtlkitError as exc:
        doc = {"error": str(exc), "type": type(exc).__name__}
    except Exception:  # any failure: reported to the launcher with its traceback, exit 1
        doc = {"error": traceback.format_exc(), "type": "InternalError"}
    finally:
        if dist.is_initialized():
            with contextlib.suppress(RuntimeError):
                dist.destroy_process_group()
    out.write_text(json.dumps(doc, default=str))
    if "error" in doc:
        sys.exit(1)  # this child process's exit status: the launcher stops the other ranks


def launch(fn: Callable[[int], Any], nproc: int) -> Any:
    """Run ``fn(rank)`` in ``nproc`` spawned processes of one gloo group (see the module
    docstring) and return rank 0's result (JSON-able). ``fn`` must be picklable (a module-level
    function or a ``functools.partial`` of one). ``nproc == 1`` runs ``fn(0)`` here. An
    LtlkitError in a rank is raised again here with its message; any other failure raises
    InternalError with the rank's traceback, after the other ranks are stopped."""
    if not (isinstance(nproc, int) and nproc >= 1):
        raise ConfigError(f"--nproc must be an integer >= 1, got {nproc!r}")
    if nproc == 1:
        return fn(0)
    with tempfile.TemporaryDirectory(prefix="ltlkit-ddp-") as folder:
        ctx = mp.get_context("spawn")
        port = _free_port()
        procs = [ctx.Process(target=_entry, args=(r, fn, nproc, port, folder))
                 for r in range(nproc)]
        for p in procs:
            p.start()
        while any(p.is_alive() for p in procs):
            if any(p.exitcode not in (None, 0) for p in procs):
                time.sleep(1.0)  # let the failed rank's report land, then stop the others
                for p in procs:
                    if p.is_alive():
                        p.terminate()
            time.sleep(0.05)
        for p in procs:
            p.join()
        docs = []
        for r in range(nproc):
            path = Path(folder) / f"rank{r}.json"
            docs.append(json.loads(path.read_text()) if path.exists() else
                        {"error": f"exited with status {procs[r].exitcode}",
                         "type": "InternalError"})
        for r, doc in enumerate(docs):
            if "error" in doc:
                _raise(r, doc)
        return docs[0]["result"]


def _raise(r: int, doc: dict[str, Any]) -> None:
    import ltlkit.errors as errors

    cls = getattr(errors, str(doc.get("type")), None)
    if isinstance(cls, type) and issubclass(cls, LtlkitError) and cls is not InternalError:
        with contextlib.suppress(TypeError):
            raise cls(f"training process {r}: {doc['error']}")
    raise InternalError(f"internal error: training process {r} failed: {doc['error']}")
