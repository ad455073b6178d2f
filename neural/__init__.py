"""ltlkit.neural: datasets, encoders, fusion transformer, decoders, adversarial generator,
training and metrics. Needs the ``neural`` extra (torch).

Names are loaded on first use: ``import ltlkit.neural`` imports neither torch nor
sentence-transformers; the torch ``Dataset`` (:class:`SampleDataset`, :func:`collate`) imports
torch when it is first touched.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# public name -> module that defines it
_EXPORTS = {
    # data (H7)
    "Task": "ltlkit.neural.tasks",
    "TASKS": "ltlkit.neural.tasks",
    "TASK_LABELS": "ltlkit.neural.tasks",
    "ACTIONS": "ltlkit.neural.tasks",
    "OBJECTS": "ltlkit.neural.tasks",
    "KITCHEN_APS": "ltlkit.neural.tasks",
    "task": "ltlkit.neural.tasks",
    "Sample": "ltlkit.neural.sample",
    "KitchenDataset": "ltlkit.neural.dataset",
    "DatasetConfig": "ltlkit.neural.dataset",
    "DemoConfig": "ltlkit.neural.demos",
    "DemoGenerator": "ltlkit.neural.demos",
    "load_natsgld": "ltlkit.neural.natsgld",
    "NatsgldReport": "ltlkit.neural.natsgld",
    "is_instruction": "ltlkit.neural.natsgld",
    "load_nl2ltl": "ltlkit.neural.nl2ltl",
    "Embedder": "ltlkit.neural.embed",
    "IntentClassifier": "ltlkit.neural.intent",
    "Intent": "ltlkit.neural.intent",
    "SessionContext": "ltlkit.neural.intent",
    "evaluate_intent": "ltlkit.neural.intent",
    "TrajectoryScaler": "ltlkit.neural.preprocess",
    "preprocess_gesture": "ltlkit.neural.preprocess",
    "synth_gesture": "ltlkit.neural.gesture",
    "SampleDataset": "ltlkit.neural.torchdata",  # imports torch
    "collate": "ltlkit.neural.torchdata",  # imports torch
    "make_loader": "ltlkit.neural.torchdata",  # imports torch
}

__all__ = [
    "ACTIONS",
    "KITCHEN_APS",
    "OBJECTS",
    "TASKS",
    "TASK_LABELS",
    "DatasetConfig",
    "DemoConfig",
    "DemoGenerator",
    "Embedder",
    "Intent",
    "IntentClassifier",
    "KitchenDataset",
    "NatsgldReport",
    "Sample",
    "SampleDataset",
    "SessionContext",
    "Task",
    "TrajectoryScaler",
    "collate",
    "evaluate_intent",
    "is_instruction",
    "load_natsgld",
    "load_nl2ltl",
    "make_loader",
    "preprocess_gesture",
    "synth_gesture",
    "task",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'ltlkit.neural' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__


if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.neural.dataset import DatasetConfig, KitchenDataset
    from ltlkit.neural.demos import DemoConfig, DemoGenerator
    from ltlkit.neural.embed import Embedder
    from ltlkit.neural.gesture import synth_gesture
    from ltlkit.neural.intent import Intent, IntentClassifier, SessionContext, evaluate_intent
    from ltlkit.neural.natsgld import NatsgldReport, is_instruction, load_natsgld
    from ltlkit.neural.nl2ltl import load_nl2ltl
    from ltlkit.neural.preprocess import TrajectoryScaler, preprocess_gesture
    from ltlkit.neural.sample import Sample
    from ltlkit.neural.tasks import ACTIONS, KITCHEN_APS, OBJECTS, TASK_LABELS, TASKS, Task, task
    from ltlkit.neural.torchdata import SampleDataset, collate, make_loader
