"""Optional NatSGLD feature files: the LTL/gesture ``.npz`` and the keypoint archives.

``natsgld_LTL_v1.0_sample.npz`` (keys ``data`` (N, 9) and ``fields`` = DBSN, PID, SID, Speech,
Gestures, Gestures_len, LTL, GTA, GTO) is referenced by the NatSGLD loader scripts but is not in
the public repository; when a file like it is present, its gestures are attached to the
metadata rows with the same (PID, SID). Gestures are read as 2-D pose frames ``(F, 18, 2)`` (a
confidence of 1 is added) or ``(F, 18, 3)``; anything else is reported, not guessed.
The ``pNN_keypoints.json.zip`` archives are detected and reported, not read.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ltlkit.errors import DataError
from ltlkit.neural.data.sample import N_JOINTS

__all__ = ["find_feature_files", "load_gestures"]

_FIELDS = ("DBSN", "PID", "SID", "Speech", "Gestures", "Gestures_len", "LTL", "GTA", "GTO")


def find_feature_files(root: Path) -> tuple[list[Path], list[Path]]:
    """(LTL/gesture ``.npz`` files, keypoint ``.zip`` archives) under ``root``."""
    return (sorted(root.rglob("*LTL*.npz")), sorted(root.rglob("*keypoints*.zip")))


def _gesture(raw: object, length: object, where: str) -> np.ndarray:
    g = np.asarray(raw, dtype=np.float32)
    n = int(length) if length is not None else len(g)  # type: ignore[call-overload]
    g = g[:n] if g.ndim >= 2 else g
    if g.ndim == 2 and g.shape[1] in (2 * N_JOINTS, 3 * N_JOINTS):
        g = g.reshape(len(g), N_JOINTS, -1)
    if g.ndim != 3 or g.shape[1] != N_JOINTS or g.shape[2] not in (2, 3) or len(g) == 0:
        raise DataError(f"{where}: gesture of shape {g.shape} is not (F, {N_JOINTS}, 2|3)")
    if g.shape[2] == 2:
        g = np.concatenate([g, np.ones(g.shape[:2] + (1,), np.float32)], axis=-1)
    return g


def load_gestures(path: Path) -> tuple[dict[tuple[str, int], np.ndarray], list[str]]:
    """Gestures by (PID, SID) from an LTL ``.npz``, and warnings for rows that were skipped."""
    try:
        with np.load(path, allow_pickle=True) as doc:
            data, fields = doc["data"], [str(f) for f in doc["fields"]]
    except (OSError, ValueError, KeyError) as exc:
        raise DataError(f"{path}: cannot read NatSGLD feature file (keys data, fields): "
                        f"{exc}") from exc
    missing = [f for f in ("PID", "SID", "Gestures") if f not in fields]
    if missing or data.ndim != 2 or data.shape[1] != len(fields):
        raise DataError(f"{path}: fields {fields} / data {data.shape} lack {missing or 'shape'}")
    col = {f: fields.index(f) for f in _FIELDS if f in fields}
    out, warnings = {}, []
    for i, row in enumerate(data):
        where = f"{path.name} row {i}"
        try:
            key = (str(int(row[col["PID"]])), int(row[col["SID"]]))
            length = row[col["Gestures_len"]] if "Gestures_len" in col else None
            out[key] = _gesture(row[col["Gestures"]], length, where)
        except (DataError, TypeError, ValueError) as exc:
            warnings.append(f"{where}: gesture skipped ({exc})")
    return out, warnings
