"""Optional NatSGLD feature files: the LTL/gesture ``.npz`` and the keypoint archives.

``natsgld_LTL_v1.0_sample.npz`` (keys ``data`` (N, 9) and ``fields`` = DBSN, PID, SID, Speech,
Gestures, Gestures_len, LTL, GTA, GTO) is referenced by the NatSGLD loader scripts but is not in
the public repository; when a file like it is present, its gestures are attached to the
metadata rows with the same (PID, SID). Gestures are read as 2-D pose frames ``(F, 18, 2)`` (a
confidence of 1 is added) or ``(F, 18, 3)``; anything else is reported, not guessed.
The ``pNN_keypoints.json.zip`` archives are detected and reported, not read.

Files are read with ``allow_pickle=False``: unpickling a file can run any code its author
chose, so nothing found under a dataset root is ever unpickled. That rules out the loader
scripts' layout, whose ``data`` is an array of Python objects (numbers, text and gesture arrays
of varying length in one table): such a file raises :class:`~ltlkit.errors.DataError` naming
it and the array. The same content in plain arrays, one per field, is read:

- ``PID`` (N,) and ``SID`` (N,) integers;
- ``Gestures`` (N, F, 18, 2|3) or (N, F, 36|54) floats, rows padded to a common F;
- ``Gestures_len`` (N,) integers, the real frames of each row (optional: all F);

other keys (``LTL``, ``Speech``, ... as string arrays) are ignored. A one-off conversion, in a
session that trusts the file (load it with numpy's pickle-enabled loader there, never through
ltlkit), then ``np.savez`` of each column of ``d["data"]`` stacked as a plain array (gestures
zero-padded to the longest).
"""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ltlkit.errors import DataError
from ltlkit.neural.data.sample import N_JOINTS

__all__ = ["find_feature_files", "load_gestures"]


def find_feature_files(root: Path) -> tuple[list[Path], list[Path]]:
    """(LTL/gesture ``.npz`` files, keypoint ``.zip`` archives) under ``root``."""
    return (sorted(root.rglob("*LTL*.npz")), sorted(root.rglob("*keypoints*.zip")))


def _gesture(raw: object, length: object, where: str) -> np.ndarray:
    g = np.asarray(raw, dtype=np.float32)
    n = int(length) if length is not None else len(g)  # type: ignore[call-overload]
    if g.ndim >= 2 and not 1 <= n <= len(g):
        raise DataError(f"{where}: Gestures_len {n} is not within 1..{len(g)} frames")
    g = g[:n] if g.ndim >= 2 else g
    if g.ndim == 2 and g.shape[1] in (2 * N_JOINTS, 3 * N_JOINTS):
        g = g.reshape(len(g), N_JOINTS, -1)
    if g.ndim != 3 or g.shape[1] != N_JOINTS or g.shape[2] not in (2, 3) or len(g) == 0:
        raise DataError(f"{where}: gesture of shape {g.shape} is not (F, {N_JOINTS}, 2|3)")
    if g.shape[2] == 2:
        g = np.concatenate([g, np.ones((*g.shape[:2], 1), np.float32)], axis=-1)
    return g


def _arrays(path: Path) -> dict[str, np.ndarray]:
    """Every array of an ``.npz``, read without unpickling (DataError naming the file, and the
    array that would need unpickling)."""
    try:
        doc = np.load(path, allow_pickle=False)
    except ValueError as exc:  # numpy: "Cannot load file containing pickled data when ..."
        if "allow_pickle" in str(exc):
            raise DataError(_pickled(path, "the file is a pickle")) from None
        raise DataError(f"{path}: cannot read NatSGLD feature file: {exc}") from None
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise DataError(f"{path}: cannot read NatSGLD feature file: {exc}") from None
    if not isinstance(doc, np.lib.npyio.NpzFile):
        raise DataError(f"{path}: expected an .npz archive of named arrays, got one array")
    out = {}
    with doc:
        for key in doc.files:
            try:
                out[key] = doc[key]
            except ValueError as exc:  # "Object arrays cannot be loaded when allow_pickle=..."
                if "allow_pickle" in str(exc):
                    raise DataError(_pickled(path, f"array {key!r} holds Python objects")
                                    ) from None
                raise DataError(f"{path}: array {key!r}: {exc}") from None
            except (OSError, EOFError, zipfile.BadZipFile) as exc:
                raise DataError(f"{path}: array {key!r}: {exc}") from None
    return out


def _pickled(path: Path, what: str) -> str:
    return (f"{path}: {what}, which only unpickling can read, and unpickling a file can run "
            "arbitrary code: refused. Save the fields as plain arrays (PID, SID, Gestures, "
            "Gestures_len; see ltlkit.neural.data.natsgld_features) or move the file out of "
            "the dataset folder")


def load_gestures(path: Path) -> tuple[dict[tuple[str, int], np.ndarray], list[str]]:
    """Gestures by (PID, SID) from an LTL ``.npz`` (plain arrays per field, see the module
    docstring), and warnings for rows that were skipped. A file that would need unpickling,
    or lacks ``PID``, ``SID`` or ``Gestures``, raises DataError naming it."""
    doc = _arrays(path)
    missing = [f for f in ("PID", "SID", "Gestures") if f not in doc]
    if missing:
        raise DataError(f"{path}: NatSGLD feature file lacks the array(s) {', '.join(missing)} "
                        f"(found: {', '.join(sorted(doc)) or 'none'})")
    pid, sid, gestures = doc["PID"], doc["SID"], doc["Gestures"]
    length = doc.get("Gestures_len")
    n = len(gestures) if gestures.ndim else -1
    bad = [k for k, a in (("PID", pid), ("SID", sid), ("Gestures_len", length))
           if a is not None and (a.ndim != 1 or len(a) != n)]
    if n < 0 or bad:
        raise DataError(f"{path}: PID, SID and Gestures_len must be (N,) arrays and Gestures "
                        f"(N, F, ...) with the same N; got Gestures {gestures.shape}, "
                        + ", ".join(f"{k} {doc[k].shape}" for k in bad or ["PID"]))
    out, warnings = {}, []
    for i in range(n):
        where = f"{path.name} row {i}"
        try:
            key = (str(int(pid[i])), int(sid[i]))
            out[key] = _gesture(gestures[i], None if length is None else length[i], where)
        except (DataError, TypeError, ValueError) as exc:
            warnings.append(f"{where}: gesture skipped ({exc})")
    return out, warnings
