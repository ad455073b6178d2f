"""The compiled monitor kernel (ltlkit._monitor_kernel) against the numpy path and Spot, and
the on-disk table cache (ltlkit._monitor_cache): reuse, invalidation, damaged files rebuilt."""
from __future__ import annotations

import logging
import zipfile

import numpy as np
import pytest
import spot

from ltlkit import _monitor_cache, _monitor_kernel
from ltlkit._spot import automata
from ltlkit.errors import ConfigError, DataError, TranslationError
from ltlkit.monitor import Monitor, _compile

pytest.importorskip("numba")

APS = ["a", "b", "c", "d"]


def _letter(aps: list[str], row: np.ndarray) -> str:
    return "&".join(p if v else "!" + p for p, v in zip(aps, row, strict=True))


def _lasso_word(aps: list[str], rows: np.ndarray) -> spot.twa_graph:
    """``rows[:-1] · rows[-1]^ω``."""
    steps = [_letter(aps, r) for r in rows[:-1]]
    return spot.parse_word(";".join([*steps, f"cycle{{{_letter(aps, rows[-1])}}}"])
                           ).as_automaton()


def _prefix_word(aps: list[str], rows: np.ndarray) -> spot.twa_graph:
    """Every infinite extension of ``rows``."""
    return spot.parse_word(";".join([*(_letter(aps, r) for r in rows), "cycle{1}"])
                           ).as_automaton()


def _finite_word(aps: list[str], rows: np.ndarray) -> spot.twa_graph:
    steps = ["alive&" + _letter(aps, r) for r in rows]
    return spot.parse_word(";".join([*steps, "cycle{!alive}"])).as_automaton()


def _same(a, b) -> None:
    np.testing.assert_array_equal(a.codes, b.codes)
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(a.decided, b.decided)
    np.testing.assert_array_equal(a.lengths, b.lengths)


@pytest.mark.parametrize("semantics", ["finite", "lasso", "rv"])
def test_compiled_agrees_with_numpy_and_spot(semantics):
    aps = [*APS, "e"]  # a column no formula reads
    rng = np.random.default_rng({"finite": 1, "lasso": 2, "rv": 3}[semantics])
    gen = spot.randltl(APS, seed=7, tree_size=(6, 18))
    formulas = ["1", "0", "a U b", "G a", "F(a & X[!] b)", *(str(next(gen)) for _ in range(25))]
    checked = 0
    for f in formulas:
        try:
            m = Monitor(f, semantics, aps=aps)
        except TranslationError:
            continue
        vals = rng.random((60, 14, len(aps))) < rng.uniform(0.2, 0.8)     # (B, T, 5)
        lengths = rng.integers(1, 15, size=60)
        compiled = m.check_batch(vals, lengths, engine="compiled")
        _same(m.check_batch(vals, lengths, engine="numpy"), compiled)
        _same(m.check_batch(np.asfortranarray(vals), lengths, engine="compiled"), compiled)
        spot_f = spot.formula(f)
        if semantics == "finite":
            oracle = spot.translate(spot.from_ltlf(spot_f))
        else:
            oracle, negated = spot.translate(spot_f), spot.translate(spot.formula_Not(spot_f))
        for i in range(0, 60, 6):
            rows = vals[i, :lengths[i], :4]
            if semantics == "finite":
                want = 1 if oracle.intersects(_finite_word(APS, rows)) else -1
            elif semantics == "lasso":
                want = 1 if oracle.intersects(_lasso_word(APS, rows)) else -1
            else:
                word = _prefix_word(APS, rows)
                want = (-1 if not oracle.intersects(word)
                        else 1 if not negated.intersects(word) else 0)
            assert compiled.codes[i] == want, (f, semantics, i)
            checked += 1
    assert checked >= 200


@pytest.mark.parametrize("aps", [["a"], ["a", "b"], ["d", "a", "c", "b"]])
@pytest.mark.parametrize("semantics", ["finite", "lasso", "rv"])
def test_word_walk_agrees_with_numpy(aps, semantics):
    """1, 2 or 4 columns: the kernel reads each letter as one word of bool bytes (columns in
    any order, some unread); same verdicts, steps and flags as the numpy path."""
    rng = np.random.default_rng(len(aps))
    gen = spot.randltl(aps, seed=len(aps) + 10, tree_size=(4, 14))
    for f in ["1", "0", *(str(next(gen)) for _ in range(12))]:
        m = Monitor(f, semantics, aps=aps)
        vals = rng.random((70, 13, len(aps))) < rng.uniform(0.2, 0.8)     # (B, T, k)
        lengths = rng.integers(1, 14, size=70)
        compiled = m.check_batch(vals, lengths, engine="compiled")
        _same(m.check_batch(vals, lengths, engine="numpy"), compiled)
        _same(m.check_batch(np.asfortranarray(vals), lengths, engine="compiled"), compiled)


def test_compiled_parallel_walk_agrees(monkeypatch):
    monkeypatch.setattr(_monitor_kernel, "PARALLEL_MIN_STEPS", 0)
    monkeypatch.setenv("LTLKIT_MONITOR_THREADS", "2")
    rng = np.random.default_rng(5)
    vals = rng.random((500, 20, 4)) < 0.5
    lengths = rng.integers(1, 21, size=500)
    for f in ["a U (b & X c)", "G(a -> F b)", "F G d"]:
        m = Monitor(f, aps=APS)
        _same(m.check_batch(vals, lengths, engine="numpy"),
              m.check_batch(vals, lengths, engine="compiled"))


def test_engine_choices():
    m = Monitor("a U b", aps=APS)
    with pytest.raises(ConfigError, match="engine must be one of"):
        m.check_batch(np.zeros((1, 2, 4), dtype=bool), engine="fast")  # type: ignore[arg-type]
    m.check_batch(np.zeros((1, 2, 4), dtype=bool), engine="compiled")  # loads the kernel
    assert _monitor_kernel.loaded()
    assert m._compiled("auto", 10_000) and not m._compiled("auto", 10)
    assert not m._compiled("numpy", 10_000)
    loops = Monitor("G F a", "lasso", aps=APS)  # lassos with loops stay on the numpy path
    vals = np.zeros((2, 4, 4), dtype=bool)
    vals[0, 3, 0] = True
    out = loops.check_batch(vals, loops=np.array([2, -1]), engine="compiled")
    assert out.codes.tolist() == [1, -1] and out.loops.tolist() == [2, -1]


def _fresh() -> None:
    automata.compile_tables.cache_clear()
    automata._finite_automaton.cache_clear()
    automata._parity_automaton.cache_clear()
    _compile.cache_clear()


def _verdicts(m: Monitor) -> np.ndarray:
    rng = np.random.default_rng(0)
    vals = rng.random((50, 10, 4)) < 0.5
    out = m.check_batch(vals, engine="numpy")
    return np.stack([out.codes, out.steps])


@pytest.mark.parametrize("semantics", ["finite", "lasso"])
def test_disk_cache_is_reused(tmp_path, semantics):
    f = "G(a -> F b) & (c U d)"
    _fresh()
    first = Monitor(f, semantics, aps=APS, cache_dir=tmp_path)
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1
    stamp = files[0].stat().st_mtime_ns
    _fresh()
    again = Monitor(f, semantics, aps=APS, cache_dir=tmp_path)
    assert files[0].stat().st_mtime_ns == stamp  # read, not rewritten
    assert again._tables is not first._tables
    np.testing.assert_array_equal(_verdicts(first), _verdicts(again))
    for name in ("edge_dst", "edge_guard", "node_var", "dead", "good"):
        np.testing.assert_array_equal(getattr(first._tables, name),
                                      getattr(again._tables, name))


def _corrupt_garbage(path):
    path.write_bytes(b"not a zip file at all")


def _corrupt_truncated(path):
    path.write_bytes(path.read_bytes()[:100])


def _corrupt_tampered(path):  # a valid NPZ whose successor table was edited
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: np.array(npz[k]) for k in npz.files}
    arrays["edge_dst"] = (arrays["edge_dst"] + 1) % arrays["edge_dst"].shape[0]
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _corrupt_pickled(path):  # an object array: loading it would need pickle
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: np.array(npz[k]) for k in npz.files}
    arrays["dead"] = np.array([object()] * 3, dtype=object)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _corrupt_other_formula(path):  # a well-formed file of another formula under this name
    other = Monitor("a U b", aps=APS, cache_dir=path.parent / "other")._tables
    _monitor_cache._save(path, other)


@pytest.mark.parametrize("damage", [_corrupt_garbage, _corrupt_truncated, _corrupt_tampered,
                                    _corrupt_pickled, _corrupt_other_formula])
def test_damaged_cache_file_is_rebuilt(tmp_path, damage, caplog):
    f = "F(a & X b) | G c"
    _fresh()
    want = _verdicts(Monitor(f, aps=APS))
    Monitor(f, aps=APS, cache_dir=tmp_path)
    (path,) = tmp_path.glob("*.npz")
    damage(path)
    _fresh()
    with caplog.at_level(logging.WARNING, logger="ltlkit._monitor_cache"):
        rebuilt = Monitor(f, aps=APS, cache_dir=tmp_path)
    assert "rebuilding" in caplog.text
    np.testing.assert_array_equal(_verdicts(rebuilt), want)
    assert zipfile.is_zipfile(path)
    _monitor_cache._load(path, f, "finite")  # the rebuilt file is valid again


def test_cache_invalidates_when_code_or_spot_changes(tmp_path, monkeypatch):
    f = "a U (b & c)"
    _fresh()
    Monitor(f, aps=APS, cache_dir=tmp_path)
    old = set(tmp_path.glob("*.npz"))
    monkeypatch.setattr(_monitor_cache, "code_hash", lambda: "another version")
    _fresh()
    Monitor(f, aps=APS, cache_dir=tmp_path)
    new = set(tmp_path.glob("*.npz")) - old
    assert len(new) == 1  # a new key, a new file
    (path,) = old
    with pytest.raises(DataError, match="header does not match"):
        _monitor_cache._load(path, f, "finite")  # the old file is not read as this version


def test_cache_dir_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("LTLKIT_CACHE_DIR", str(tmp_path))
    _fresh()
    Monitor("F d", "rv", aps=APS)
    assert len(list((tmp_path / "monitor").glob("*.npz"))) == 1
