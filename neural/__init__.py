"""ltlkit.neural: datasets, encoders, fusion transformer, decoders, adversarial generator,
training and metrics. Needs the ``neural`` extra (torch).

Names are loaded on first use: ``import ltlkit.neural`` imports neither torch nor
sentence-transformers; the torch ``Dataset`` (:class:`SampleDataset`, :func:`collate`) imports
torch when it is first touched.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from ltlkit._lazy import lazy_exports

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
    # models, training, evaluation (H8); the model modules import torch
    "InstructionToLTL": "ltlkit.neural.ltl_decoder",
    "StagedModel": "ltlkit.neural.traj_decoder",
    "TrajectoryDecoder": "ltlkit.neural.traj_decoder",
    "trajectory_loss": "ltlkit.neural.traj_decoder",
    "AdversarialModel": "ltlkit.neural.gan",
    "Generator": "ltlkit.neural.gan",
    "Discriminator": "ltlkit.neural.gan",
    "FusionTransformer": "ltlkit.neural.fusion",
    "SpeechEncoder": "ltlkit.neural.encoders",
    "GestureEncoder": "ltlkit.neural.encoders",
    "HistoryEncoder": "ltlkit.neural.encoders",
    "LTLEncoder": "ltlkit.neural.encoders",
    "LTLConfig": "ltlkit.neural.config",
    "StagedConfig": "ltlkit.neural.config",
    "GANConfig": "ltlkit.neural.config",
    "TrainConfig": "ltlkit.neural.config",
    "RunConfig": "ltlkit.neural.config",
    "load_run_config": "ltlkit.neural.config",
    "Trainer": "ltlkit.neural.train",
    "train_run": "ltlkit.neural.experiment",
    "retest_run": "ltlkit.neural.experiment",
    "load_generator": "ltlkit.neural.pretrained",
    "load_ltl_model": "ltlkit.neural.pretrained",
    "default_run_dir": "ltlkit.neural.pretrained",
    "train_default": "ltlkit.neural.pretrained",
    "TrajectorySampler": "ltlkit.neural.pretrained",
    "LTLTranslator": "ltlkit.neural.pretrained",
    "ade": "ltlkit.neural.metrics",
    "fde": "ltlkit.neural.metrics",
    "trajectory_errors": "ltlkit.neural.metrics",
    "exact_match": "ltlkit.neural.metrics",
    "prefix_accuracy": "ltlkit.neural.metrics",
    "paren_balance": "ltlkit.neural.metrics",
    "validity": "ltlkit.neural.metrics",
    "semantic_accuracy": "ltlkit.neural.metrics",
    "formal_report": "ltlkit.neural.formal_eval",
    "compare_runs": "ltlkit.neural.evaluation",
    "ModelBundle": "ltlkit.neural.bundle",
}

__all__ = [
    "ACTIONS",
    "KITCHEN_APS",
    "OBJECTS",
    "TASKS",
    "TASK_LABELS",
    "AdversarialModel",
    "DatasetConfig",
    "DemoConfig",
    "DemoGenerator",
    "Discriminator",
    "Embedder",
    "FusionTransformer",
    "GANConfig",
    "Generator",
    "GestureEncoder",
    "HistoryEncoder",
    "InstructionToLTL",
    "Intent",
    "IntentClassifier",
    "KitchenDataset",
    "LTLConfig",
    "LTLEncoder",
    "LTLTranslator",
    "ModelBundle",
    "NatsgldReport",
    "RunConfig",
    "Sample",
    "SampleDataset",
    "SessionContext",
    "SpeechEncoder",
    "StagedConfig",
    "StagedModel",
    "Task",
    "TrainConfig",
    "Trainer",
    "TrajectoryDecoder",
    "TrajectorySampler",
    "TrajectoryScaler",
    "ade",
    "collate",
    "compare_runs",
    "default_run_dir",
    "evaluate_intent",
    "exact_match",
    "fde",
    "formal_report",
    "is_instruction",
    "load_generator",
    "load_ltl_model",
    "load_natsgld",
    "load_nl2ltl",
    "load_run_config",
    "make_loader",
    "paren_balance",
    "prefix_accuracy",
    "preprocess_gesture",
    "retest_run",
    "semantic_accuracy",
    "synth_gesture",
    "task",
    "train_default",
    "train_run",
    "trajectory_errors",
    "trajectory_loss",
    "validity",
]


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, __all__)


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
