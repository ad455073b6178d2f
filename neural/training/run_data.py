"""The data of one training run: kitchen splits, tokenizer, scaler, loaders and metadata."""
from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ltlkit.errors import DataError
from ltlkit.neural.models.config import RunConfig

__all__ = ["DataBundle", "build_data", "plan_cache_dir"]

log = logging.getLogger(__name__)


@dataclass
class DataBundle:
    """Samples per split, their loaders, the tokenizer, the train-fitted scaler and metadata."""

    samples: dict[str, list[Any]]
    loaders: dict[str, Any]
    tokenizer: Any
    scaler: Any
    workspace: Any
    meta: dict[str, Any]
    dataset: Any = None  # the DatasetConfig the samples were built with (its DemoConfig plans)


def plan_cache_dir() -> Path:
    """Where verified demonstration plans are cached between runs."""
    from ltlkit.neural.data.embeddings import default_cache_dir

    return default_cache_dir().parent / "plans"


def build_data(cfg: RunConfig, *, progress: bool = True, embedder: Any = None,
               dataset: Any = None) -> DataBundle:
    """Build the kitchen dataset of ``cfg.train`` with speech embeddings and split it.

    Splits are by participant (test speakers unseen, using held-out phrasings too); the
    trajectory scaler is fitted on the training split only. ``dataset`` (a
    :class:`~ltlkit.neural.data.kitchen.DatasetConfig`) replaces the default dataset options.
    """
    from torch.utils.data import DataLoader

    from ltlkit.neural.data.embeddings import Embedder
    from ltlkit.neural.data.kitchen import DatasetConfig, KitchenDataset
    from ltlkit.neural.data.loaders import SampleDataset
    from ltlkit.neural.data.tasks import ACTIONS, KITCHEN_APS, OBJECTS, TASK_LABELS
    from ltlkit.workspace import Workspace

    t = cfg.train
    dcfg = dataset or DatasetConfig(participants=t.participants, fractions=(
        1 - t.val_fraction - t.test_fraction, t.val_fraction, t.test_fraction))
    embedder = embedder or Embedder(progress=progress)
    data = KitchenDataset.build(t.n_samples, t.data_seed, config=dcfg, embedder=embedder,
                                plan_cache=plan_cache_dir(), progress=progress)
    from ltlkit.grammar.tokenizer import LTLTokenizer

    tokenizer = LTLTokenizer(KITCHEN_APS)
    samples = {s: data.split(s) for s in ("train", "val", "test")}
    for name, items in samples.items():
        if not items:
            raise DataError(f"the {name} split of {t.n_samples} kitchen samples is empty "
                            f"(participants {list(data.splits[name])}); raise n_samples")
    train_ds = SampleDataset(samples["train"], tokenizer=tokenizer)
    sets = {"train": train_ds}
    for s in ("val", "test"):
        sets[s] = SampleDataset(samples[s], tokenizer=tokenizer, scaler=train_ds.scaler)
    # shuffling draws from torch's global RNG, which checkpoints save: resumed runs repeat;
    # val and test in batches of at least 128: the trajectory decoders run one step per loop
    # iteration over the whole batch, so fewer batches mean fewer loops (same predictions)
    loaders = {s: DataLoader(ds, batch_size=t.batch_size if s == "train"
                             else max(t.batch_size, 128), shuffle=s == "train",
                             collate_fn=ds.collate) for s, ds in sets.items()}
    demo = dcfg.demo
    meta = {"aps": list(KITCHEN_APS), "vocab_size": int(tokenizer.vocab_size),
            "pad_id": int(tokenizer.pad_id), "tasks": list(TASK_LABELS),
            "actions": list(ACTIONS), "objects": list(OBJECTS),
            "speech_dim": int(train_ds.speech_dim), "embedder": str(embedder.model_id),
            "bounds": {"dt": demo.dt, "vmax": demo.vmax, "amax": demo.amax, "norm": "box"},
            "splits": {s: len(v) for s, v in samples.items()},
            # scaled zero displacement: the decoders pin step 0 to it (d[0] = 0)
            "first_step": [float(v) for v in train_ds.scaler.transform(np.zeros(2))],
            "participants": {s: list(data.splits[s]) for s in data.splits},
            "dataset_stats": data.stats}
    log.info("data: %s", meta["splits"])
    return DataBundle(samples, loaders, tokenizer, train_ds.scaler, Workspace.kitchen(), meta,
                      dcfg)
