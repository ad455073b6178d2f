"""Nothing ltlkit reads is unpickled: a scan of the sources for unsafe loaders, and crafted
files whose unpickling would create a marker file, fed to every reader of numpy/torch files."""
from __future__ import annotations

import ast
import os
import pickle
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("ltlkit", "neural", "synthesis", "grammar")


def _calls(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            owner = node.func.value
            name = owner.id if isinstance(owner, ast.Name) else (
                owner.attr if isinstance(owner, ast.Attribute) else "")
            yield name, node.func.attr, {k.arg: k.value for k in node.keywords}, node


def _is(value: ast.expr | None, constant: object) -> bool:
    return isinstance(value, ast.Constant) and value.value is constant


def _problems(path: Path, root: Path = ROOT) -> list[str]:
    out = []
    for owner, attr, kw, node in _calls(ast.parse(path.read_text(encoding="utf-8"))):
        where = f"{path.relative_to(root)}:{node.lineno}"
        if owner in ("np", "numpy") and attr == "load" and not _is(kw.get("allow_pickle"),
                                                                   False):
            out.append(f"{where}: np.load without allow_pickle=False")
        if owner == "torch" and attr == "load" and not _is(kw.get("weights_only"), True):
            out.append(f"{where}: torch.load without weights_only=True")
        if owner in ("pickle", "cPickle", "dill", "joblib", "marshal", "shelve", "cloudpickle") \
                and attr in ("load", "loads", "open", "Unpickler"):
            out.append(f"{where}: {owner}.{attr}")
        if owner == "yaml" and (attr in ("unsafe_load", "full_load", "load_all") or (
                attr == "load" and "Loader" not in kw)):
            out.append(f"{where}: yaml.{attr} without a safe loader")
        if owner == "yaml" and attr == "load" and isinstance(kw.get("Loader"), ast.Attribute) \
                and kw["Loader"].attr in ("Loader", "UnsafeLoader", "FullLoader", "CLoader"):
            out.append(f"{where}: yaml.load with an unsafe loader")
    return out


def test_no_unsafe_loader_in_the_sources():
    files = [p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))]
    assert len(files) > 30  # the scan sees the packages
    problems = [msg for p in files for msg in _problems(p)]
    assert problems == []


def test_the_scan_finds_what_it_looks_for(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("np.load(p)\nnp.load(p, allow_pickle=True)\ntorch.load(p)\n"
                   "pickle.loads(b)\nyaml.load(t)\nyaml.load(t, Loader=yaml.Loader)\n"
                   "np.load(p, allow_pickle=False)\ntorch.load(p, weights_only=True)\n")
    found = [m.split(": ", 1)[1] for m in _problems(bad, tmp_path)]
    assert found == ["np.load without allow_pickle=False"] * 2 + [
        "torch.load without weights_only=True", "pickle.loads",
        "yaml.load without a safe loader", "yaml.load with an unsafe loader"]


class TouchOnUnpickle:
    """Unpickling this creates the file ``path`` (a payload would run a shell command)."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (Path.touch, (Path(self.path),))


@pytest.fixture
def marker(tmp_path):
    path = tmp_path / "MARKER"
    yield path
    assert not path.exists(), "a crafted file was unpickled"


def _object_array(marker: Path) -> np.ndarray:
    arr = np.empty(2, dtype=object)
    arr[:] = [TouchOnUnpickle(marker), "x"]
    return arr


def test_embedding_cache_is_read_without_unpickling(tmp_path, marker, caplog):
    from ltlkit.neural.data.embeddings import CACHE_FILE, Embedder

    probe = Embedder("some-model", cache_dir=tmp_path, progress=False)  # the model loads lazily
    assert probe.cache_path is not None
    probe.cache_path.mkdir(parents=True)
    np.savez(probe.cache_path / CACHE_FILE, keys=_object_array(marker),
             vectors=np.zeros((2, 4), np.float32))
    again = Embedder("some-model", cache_dir=tmp_path, progress=False)
    assert again._memory == {} and "ignoring unreadable embedding cache" in caplog.text
    (probe.cache_path / CACHE_FILE).unlink()  # the earlier two-file layout, pickled
    np.save(probe.cache_path / "vectors.npy", _object_array(marker))
    (probe.cache_path / "keys.json").write_text('["a", "b"]')
    assert Embedder("some-model", cache_dir=tmp_path, progress=False)._memory == {}


def test_embedding_cache_round_trip_is_atomic(tmp_path, monkeypatch):
    from ltlkit.neural.data.embeddings import CACHE_FILE, Embedder

    emb = Embedder("some-model", cache_dir=tmp_path, progress=False)
    emb._memory = {"k1": np.ones(4, np.float32)}
    emb._save_cache()
    assert Embedder("some-model", cache_dir=tmp_path, progress=False)._memory.keys() == {"k1"}
    before = (emb.cache_path / CACHE_FILE).read_bytes()

    def broken(file, **arrays):  # a write that fails half-way
        Path(file).write_bytes(b"PK half an archive")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez", broken)
    emb._memory["k2"] = np.zeros(4, np.float32)
    emb._save_cache()  # logged, not raised: the cache only saves time
    assert (emb.cache_path / CACHE_FILE).read_bytes() == before
    assert sorted(p.name for p in emb.cache_path.iterdir()) == [CACHE_FILE]


def test_plan_cache_is_read_without_unpickling(tmp_path, marker):
    from ltlkit.neural.data.demonstrations import _read_plan

    path = tmp_path / "plan.npy"
    np.save(path, _object_array(marker))
    assert _read_plan(path) is None
    path.write_bytes(pickle.dumps(TouchOnUnpickle(marker)))
    assert _read_plan(path) is None
    np.save(path, np.zeros((5, 2)))
    assert _read_plan(path).shape == (5, 2)


def test_checkpoint_is_read_without_unpickling(tmp_path, marker):
    torch = pytest.importorskip("torch")
    from ltlkit.errors import CheckpointError
    from ltlkit.neural.training.trainer import load_checkpoint

    path = tmp_path / "checkpoint.pt"
    torch.save({"epoch": 1, "modules": {}, "payload": TouchOnUnpickle(marker)}, path)
    with pytest.raises(CheckpointError, match="cannot read checkpoint"):
        load_checkpoint(path, modules={})


def test_trajectory_npz_is_read_without_unpickling(tmp_path, marker):
    from ltlkit.errors import LtlkitError
    from ltlkit.trajectory import Trajectory

    path = tmp_path / "t.npz"
    np.savez(path, points=_object_array(marker), dt=np.array(0.1))
    with pytest.raises(LtlkitError):
        Trajectory.load(path)


def test_no_marker_is_left_by_the_control(tmp_path):
    """The payload is live: numpy's unsafe mode does run it (so the tests above mean it)."""
    marker = tmp_path / "MARKER"
    np.save(tmp_path / "x.npy", _object_array(marker))
    np.load(tmp_path / "x.npy", allow_pickle=True)
    assert marker.exists()
    os.remove(marker)
