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
    "Task": "ltlkit.neural.data.tasks",
    "TASKS": "ltlkit.neural.data.tasks",
    "TASK_LABELS": "ltlkit.neural.data.tasks",
    "ACTIONS": "ltlkit.neural.data.tasks",
    "OBJECTS": "ltlkit.neural.data.tasks",
    "KITCHEN_APS": "ltlkit.neural.data.tasks",
    "task": "ltlkit.neural.data.tasks",
    "Sample": "ltlkit.neural.data.sample",
    "KitchenDataset": "ltlkit.neural.data.kitchen",
    "DatasetConfig": "ltlkit.neural.data.kitchen",
    "DemoConfig": "ltlkit.neural.data.demonstrations",
    "DemoGenerator": "ltlkit.neural.data.demonstrations",
    "load_natsgld": "ltlkit.neural.data.natsgld",
    "NatsgldReport": "ltlkit.neural.data.natsgld",
    "is_instruction": "ltlkit.neural.data.natsgld",
    "load_nl2ltl": "ltlkit.neural.data.nl2ltl",
    "Embedder": "ltlkit.neural.data.embeddings",
    "IntentClassifier": "ltlkit.neural.intent",
    "Intent": "ltlkit.neural.intent",
    "SessionContext": "ltlkit.neural.intent",
    "evaluate_intent": "ltlkit.neural.intent",
    "TrajectoryScaler": "ltlkit.neural.data.preprocess",
    "preprocess_gesture": "ltlkit.neural.data.preprocess",
    "synth_gesture": "ltlkit.neural.data.gestures",
    "point_at": "ltlkit.neural.data.gestures",
    "mime": "ltlkit.neural.data.gestures",
    "Person": "ltlkit.neural.data.gestures",
    "LayoutConfig": "ltlkit.neural.data.layouts",
    "random_layout": "ltlkit.neural.data.layouts",
    "layout_id": "ltlkit.neural.data.layouts",
    "render_scene": "ltlkit.neural.data.scenes",
    "Episode": "ltlkit.neural.data.episodes",
    "EpisodeMaker": "ltlkit.neural.data.episodes",
    "SampleDataset": "ltlkit.neural.data.loaders",  # imports torch
    "collate": "ltlkit.neural.data.loaders",  # imports torch
    "make_loader": "ltlkit.neural.data.loaders",  # imports torch
    # models, training, evaluation (H8); the model modules import torch
    "InstructionToLTL": "ltlkit.neural.models.ltl_decoder",
    "StagedModel": "ltlkit.neural.models.traj_decoder",
    "TrajectoryDecoder": "ltlkit.neural.models.traj_decoder",
    "trajectory_loss": "ltlkit.neural.models.traj_decoder",
    "AdversarialModel": "ltlkit.neural.models.gan",
    "Generator": "ltlkit.neural.models.gan",
    "Discriminator": "ltlkit.neural.models.gan",
    "FusionTransformer": "ltlkit.neural.models.fusion",
    "ContextEncoder": "ltlkit.neural.models.fusion",
    "SpeechEncoder": "ltlkit.neural.models.encoders",
    "GestureEncoder": "ltlkit.neural.models.encoders",
    "HistoryEncoder": "ltlkit.neural.models.encoders",
    "SceneEncoder": "ltlkit.neural.models.encoders",
    "LTLEncoder": "ltlkit.neural.models.encoders",
    "LTLConfig": "ltlkit.neural.models.config",
    "StagedConfig": "ltlkit.neural.models.config",
    "GANConfig": "ltlkit.neural.models.config",
    "TrainConfig": "ltlkit.neural.models.config",
    "RunConfig": "ltlkit.neural.models.config",
    "load_run_config": "ltlkit.neural.models.config",
    "Trainer": "ltlkit.neural.training.trainer",
    "train_run": "ltlkit.neural.training.experiment",
    "retest_run": "ltlkit.neural.training.experiment",
    "load_generator": "ltlkit.neural.pretrained",
    "load_ltl_model": "ltlkit.neural.pretrained",
    "default_run_dir": "ltlkit.neural.pretrained",
    "train_default": "ltlkit.neural.pretrained",
    "TrajectorySampler": "ltlkit.neural.pretrained",
    "LTLTranslator": "ltlkit.neural.pretrained",
    "ade": "ltlkit.neural.evaluation.metrics",
    "fde": "ltlkit.neural.evaluation.metrics",
    "trajectory_errors": "ltlkit.neural.evaluation.metrics",
    "exact_match": "ltlkit.neural.evaluation.metrics",
    "prefix_accuracy": "ltlkit.neural.evaluation.metrics",
    "paren_balance": "ltlkit.neural.evaluation.metrics",
    "validity": "ltlkit.neural.evaluation.metrics",
    "semantic_accuracy": "ltlkit.neural.evaluation.metrics",
    "formal_report": "ltlkit.neural.evaluation.formal",
    # the kitchen benchmark (issue 13): baselines, the planner reference, rows and targets
    "constant_velocity": "ltlkit.neural.evaluation.baselines",
    "straight_line": "ltlkit.neural.evaluation.baselines",
    "nearest_episode": "ltlkit.neural.evaluation.baselines",
    "planner_reference": "ltlkit.neural.evaluation.baselines",
    "compare_runs": "ltlkit.neural.reports",
    "benchmark_rows": "ltlkit.neural.reports",
    "format_benchmark": "ltlkit.neural.reports",
    "check_targets": "ltlkit.neural.reports",
    "ModelBundle": "ltlkit.neural.bundle",
}

__all__ = [
    "ACTIONS",
    "KITCHEN_APS",
    "OBJECTS",
    "TASKS",
    "TASK_LABELS",
    "AdversarialModel",
    "ContextEncoder",
    "DatasetConfig",
    "DemoConfig",
    "DemoGenerator",
    "Discriminator",
    "Embedder",
    "Episode",
    "EpisodeMaker",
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
    "LayoutConfig",
    "ModelBundle",
    "NatsgldReport",
    "Person",
    "RunConfig",
    "Sample",
    "SampleDataset",
    "SceneEncoder",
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
    "benchmark_rows",
    "check_targets",
    "collate",
    "compare_runs",
    "constant_velocity",
    "default_run_dir",
    "evaluate_intent",
    "exact_match",
    "fde",
    "formal_report",
    "format_benchmark",
    "is_instruction",
    "layout_id",
    "load_generator",
    "load_ltl_model",
    "load_natsgld",
    "load_nl2ltl",
    "load_run_config",
    "make_loader",
    "mime",
    "nearest_episode",
    "paren_balance",
    "planner_reference",
    "point_at",
    "prefix_accuracy",
    "preprocess_gesture",
    "random_layout",
    "render_scene",
    "retest_run",
    "semantic_accuracy",
    "straight_line",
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
    from ltlkit.neural.data.demonstrations import DemoConfig, DemoGenerator
    from ltlkit.neural.data.embeddings import Embedder
    from ltlkit.neural.data.episodes import Episode, EpisodeMaker
    from ltlkit.neural.data.gestures import Person, mime, point_at, synth_gesture
    from ltlkit.neural.data.kitchen import DatasetConfig, KitchenDataset
    from ltlkit.neural.data.layouts import LayoutConfig, layout_id, random_layout
    from ltlkit.neural.data.loaders import SampleDataset, collate, make_loader
    from ltlkit.neural.data.natsgld import NatsgldReport, is_instruction, load_natsgld
    from ltlkit.neural.data.nl2ltl import load_nl2ltl
    from ltlkit.neural.data.preprocess import TrajectoryScaler, preprocess_gesture
    from ltlkit.neural.data.sample import Sample
    from ltlkit.neural.data.scenes import render_scene
    from ltlkit.neural.data.tasks import (
        ACTIONS,
        KITCHEN_APS,
        OBJECTS,
        TASK_LABELS,
        TASKS,
        Task,
        task,
    )
    from ltlkit.neural.intent import Intent, IntentClassifier, SessionContext, evaluate_intent
