"""The one sample type shared by the kitchen dataset and the NatSGLD loader."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ltlkit.errors import DataError
from ltlkit.neural.data.tasks import TASK_LABELS, task

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.formula import Formula
    from ltlkit.trajectory import Trajectory
    from ltlkit.workspace import Workspace

__all__ = ["N_JOINTS", "Sample"]

N_JOINTS = 18  # OpenPose COCO-18 body keypoints


@dataclass(frozen=True, eq=False)
class Sample:
    """One instruction with whatever modalities its source has (missing ones are ``None``).

    ``gesture`` is ``(F, 18, 3)``: x, y in normalized image coordinates and a per-joint
    confidence in [0, 1]; ``speech`` an embedding ``(E,)``; ``trajectory`` a 2-D demonstration
    in normalized workspace coordinates. ``formula`` is the task's LTL (a :class:`Formula`;
    a string is parsed).

    Kitchen v2 episodes also carry their layout (``workspace``, ``layout_id``), their split,
    the top-down ``scene`` (:mod:`.scenes`), the observed history length ``observed`` (models
    see steps ``0..H-1`` of ``trajectory`` and predict the rest), what resolves a referential
    instruction (``referential``: "session" = an earlier step, "deictic" = the pointing
    gesture, "scene" = the image, e.g. "the other bowl") and the region meant (``referent``).
    """

    instruction: str
    task: str  # NatSGLD label, one of TASK_LABELS
    action: str
    object: str  # the intent's object
    formula: Formula
    trajectory: Trajectory | None = None
    speech: np.ndarray | None = None  # (E,)
    gesture: np.ndarray | None = None  # (F, 18, 3)
    participant: str = ""
    session: str = ""
    source: Literal["kitchen", "natsgld"] = "kitchen"
    uid: str = ""  # unique id within its source, e.g. "natsgld:40:row12"
    start_ms: float | None = None  # utterance time in its session (NatSGLD)
    end_ms: float | None = None
    # episodes (kitchen v2): the sample's own layout and what the checks use
    workspace: Workspace | None = None  # its layout (None: the embedded kitchen / unknown)
    layout_id: str = ""  # short stable id of the layout (layouts.layout_id)
    split: Literal["", "train", "val", "test"] = ""  # "" when the source has no split
    scene: np.ndarray | None = None  # (64, 64, 3) uint8 top-down image of the first frame
    observed: int = 10  # H: the observed history length (steps 0..H-1 of the trajectory)
    referential: Literal["", "session", "deictic", "scene"] = ""  # what resolves the object
    referent: str = ""  # the region the instruction's object means (e.g. "bowl_2")

    def __post_init__(self) -> None:
        if self.task not in TASK_LABELS:
            raise DataError(f"Sample {self.uid!r}: unknown task {self.task!r}")
        if self.source not in ("kitchen", "natsgld"):
            raise DataError(f"Sample {self.uid!r}: source must be 'kitchen' or 'natsgld', "
                            f"got {self.source!r}")
        if not isinstance(self.instruction, str):
            raise DataError(f"Sample {self.uid!r}: instruction must be a string")
        if isinstance(self.formula, str):
            from ltlkit.formula import Formula

            object.__setattr__(self, "formula", Formula.coerce(self.formula))
        if self.speech is not None:
            speech = np.asarray(self.speech, dtype=np.float32)
            if speech.ndim != 1:
                raise DataError(f"Sample {self.uid!r}: speech must be (E,), got {speech.shape}")
            object.__setattr__(self, "speech", speech)
        self._check_episode()
        if self.gesture is not None:
            gesture = np.asarray(self.gesture, dtype=np.float32)
            if gesture.ndim != 3 or gesture.shape[1:] != (N_JOINTS, 3) or len(gesture) == 0:
                raise DataError(f"Sample {self.uid!r}: gesture must be (F, {N_JOINTS}, 3) with "
                                f"F >= 1, got {gesture.shape}")
            object.__setattr__(self, "gesture", gesture)

    def _check_episode(self) -> None:
        if self.split not in ("", "train", "val", "test"):
            raise DataError(f"Sample {self.uid!r}: split must be 'train', 'val', 'test' or '', "
                            f"got {self.split!r}")
        if self.referential not in ("", "session", "deictic", "scene"):
            raise DataError(f"Sample {self.uid!r}: unknown referential kind "
                            f"{self.referential!r}")
        if isinstance(self.observed, bool) or not isinstance(self.observed, int) \
                or self.observed < 1:
            raise DataError(f"Sample {self.uid!r}: observed must be an integer >= 1, "
                            f"got {self.observed!r}")
        if self.scene is not None:
            scene = np.asarray(self.scene)
            if scene.ndim != 3 or scene.shape[2] != 3 or scene.dtype != np.uint8:
                raise DataError(f"Sample {self.uid!r}: scene must be (S, S, 3) uint8, got "
                                f"{scene.shape} {scene.dtype}")
            object.__setattr__(self, "scene", scene)

    @property
    def task_index(self) -> int:
        """Storyline position (0..27) of the task."""
        return task(self.task).index

    def to_row(self) -> dict[str, Any]:
        """A flat, human-readable row (for samples.csv)."""
        traj = self.trajectory
        return {"uid": self.uid, "source": self.source, "participant": self.participant,
                "session": self.session, "task": self.task, "action": self.action,
                "object": self.object, "instruction": self.instruction,
                "formula": str(self.formula),
                "traj_steps": 0 if traj is None else int(traj.T),
                "start": "" if traj is None else _xy(traj.points[0]),
                "end": "" if traj is None else _xy(traj.points[-1]),
                "gesture_frames": 0 if self.gesture is None else len(self.gesture),
                "has_speech": self.speech is not None, "split": self.split,
                "layout_id": self.layout_id, "has_scene": self.scene is not None,
                "observed": self.observed, "referential": self.referential,
                "referent": self.referent}


def _xy(point: np.ndarray) -> str:
    return f"{point[0]:.3f} {point[1]:.3f}"
