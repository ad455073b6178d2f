"""Monitors: an LTL formula compiled once with Spot into numpy tables, checking traces.

Three semantics (every verdict says which):

- ``finite`` (LTLf, default): the trace is the whole behaviour. As in Spot, ``X`` is the *weak*
  next (``X a`` holds at the last step) and ``X[!]`` the *strong* next (false at the last step).
- ``lasso``: infinite-word LTL over ``prefix · last^ω`` (the robot stays where it stopped),
  or, for a trace with a loop (``Trace(..., loop=k)``, ``Trajectory(..., loop=k)``, ``loops=``
  of :meth:`Monitor.check_batch`), over ``u · v^ω`` with ``u`` the steps before ``k`` and
  ``v`` the steps from ``k`` to the end: exactly, by running the formula's deterministic parity
  automaton over the prefix and then over the cycle, lap after lap, until a lap starts in a
  state an earlier lap started in.
- ``rv``: 3-valued runtime verification: satisfied if every infinite extension of the trace
  satisfies the formula, violated if none does, inconclusive otherwise.

A verdict's ``step`` (0-based) is where it was decided: for a violation, the first step after
which no continuation can satisfy; for a satisfaction, the first after which every continuation
satisfies; otherwise the last step. With a loop the step is in the prefix or in the cycle
(the verdict and its reason say which, and in which lap of the cycle when not the first); a
lasso verdict that no single step decides (``G F a`` over a cycle) is given at the last step,
and its reason names the cycle.

A loop is an infinite word, so ``finite`` and ``rv`` refuse it (:class:`TraceError`): they read
finite traces. To read a looped trace's T steps as a finite trace drop the loop first
(``trace.with_loop(None)``).

A trace given by its propositions (a list of sets, a trace file) may mention propositions the
formula does not use: they cannot change the verdict, so they are most likely typos (``bowel``
for ``bowl``, which then reads as false). :meth:`Monitor.check` and :func:`check` log a warning
naming them, the trace's file and the closest formula proposition; with ``strict=True`` they
raise :class:`~ltlkit.errors.TraceError`. The formula's propositions that a trace never
mentions are false (that is the semantics, not a warning). Traces labelled through a workspace
are not screened: their propositions are the workspace's.

Checking never calls Spot: the letters of a batch are mapped to classes of the edge guards
they satisfy (guards are BDDs over only the propositions the automaton reads, evaluated
vectorized), then the run is one table gather per step.
"""
from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Literal, get_args

import numpy as np

from ltlkit import _monitor_kernel
from ltlkit._monitor_compile import compile_formula as _compile
from ltlkit._monitor_compile import kernel_tables as _kernel_tables
from ltlkit._monitor_compile import monitor_aps
from ltlkit._monitor_compile import word_tables as _word_tables
from ltlkit._monitor_run import (
    INCONCLUSIVE,
    SATISFIED,
    VIOLATED,
    Run,
    deciding_steps,
    dense_successors,
    lasso_codes,
    letter_codes,
    loop_accepts,
    rv_codes,
)
from ltlkit._monitor_text import loop_refused, unknown_aps_message
from ltlkit._monitor_text import reason_text as _reason
from ltlkit._types import Semantics
from ltlkit._verdicts import NAMES as _NAMES
from ltlkit._verdicts import BatchVerdict, Verdict
from ltlkit.errors import ConfigError, FormulaError, MissingDependencyError, TraceError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.workspace import Workspace

__all__ = [
    "INCONCLUSIVE",
    "SATISFIED",
    "VIOLATED",
    "BatchVerdict",
    "Monitor",
    "Semantics",
    "Verdict",
    "check",
    "satisfied_batch",
    "unknown_aps_message",
]

log = logging.getLogger(__name__)

_DENSE_APS = 10  # up to this many propositions, precompute successors of all 2^m letters
#: ``engine="auto"`` runs a batch of at least this many steps (B * T) on the compiled kernel
#: even when that first imports numba and loads the kernel (about a second): the numpy path
#: needs about as long for it
AUTO_IMPORT_STEPS = 50_000_000
#: once the kernel is loaded in the process, ``engine="auto"`` uses it from this many steps
AUTO_LOADED_STEPS = 256
Engine = Literal["auto", "numpy", "compiled"]
_ENGINES = get_args(Engine)
DirectEngine = Literal["auto", "direct", "automaton"]
_DIRECT_ENGINES = get_args(DirectEngine)
#: :func:`satisfied_batch` with ``engine="auto"`` evaluates directly up to this many
#: node-steps (``B · T · |formula|``): past it, translating once and walking the table is
#: cheaper (``benchmarks/monitor.py --break-even``)
DIRECT_MAX_WORK = 300_000


class Monitor:
    """A formula compiled for one semantics; columns of valuations follow :attr:`aps`.

    ``formula`` is LTL text or a :class:`~ltlkit.formula.Formula` (FormulaError for anything
    else, e.g. ``None``). ``aps`` defaults to the formula's propositions, sorted; when given
    (e.g. a workspace's) it must contain every proposition of the formula. Compilation is
    cached in the process per ``(formula, semantics, aps)``, and on disk in ``cache_dir``
    (default ``$LTLKIT_CACHE_DIR/monitor`` when that variable is set, else no disk cache;
    :mod:`ltlkit._monitor_cache`), so repeated checks of one formula translate it once.
    Raises FormulaSyntaxError, FormulaError, TranslationError.

    Valuations are bool arrays (labels, e.g. :meth:`Workspace.label
    <ltlkit.workspace.Workspace.label>`); any other dtype raises
    :class:`~ltlkit.errors.TraceError` naming it, so raw points or 0/1 floats passed by mistake
    are never read as truth values.

    Stepping API (deterministic integer states, for planners): :attr:`initial`,
    :attr:`n_states`, :meth:`step`, :meth:`verdict_at_end`, :meth:`dead`; a state outside
    ``0 .. n_states-1`` (or not an integer) raises TraceError.
    """

    def __init__(self, formula: Any, semantics: Semantics = "finite", *,
                 aps: Sequence[str] | None = None,
                 cache_dir: str | os.PathLike[str] | None = None) -> None:
        if semantics not in get_args(Semantics):
            raise FormulaError(f"unknown semantics {semantics!r}: use one of "
                               f"{', '.join(get_args(Semantics))}")
        text = _formula_text(formula)
        self.formula = text
        self.semantics: Semantics = semantics
        from ltlkit._monitor_cache import cache_folder

        folder = cache_folder(cache_dir)
        self._tables, self.aps, self._cols = _compile(
            text, semantics, None if aps is None else tuple(aps),
            None if folder is None else str(folder))

    def __repr__(self) -> str:
        return (f"Monitor({self.formula!r}, semantics={self.semantics!r}, "
                f"states={self.n_states}, aps={self.aps})")

    # -- stepping API ------------------------------------------------------------------------
    @property
    def initial(self) -> int:
        """The state before any letter is read."""
        return self._tables.initial

    @property
    def n_states(self) -> int:
        """Number of states (states are ``0 .. n_states-1``)."""
        return self._tables.n_states

    def step(self, states: np.ndarray, vals: np.ndarray) -> np.ndarray:
        """Successors ``(N,)`` of ``states (N,)`` reading ``vals (N, n_ap)`` bool."""
        letters = self._letters(vals)
        states = self._states(states, len(letters))
        cls, dst, _ = self._classify(letters)
        return dst[cls, states]

    def _letters(self, vals: np.ndarray) -> np.ndarray:
        vals = np.asarray(vals)
        if vals.ndim != 2 or vals.shape[1] != len(self.aps):
            raise TraceError(f"letters must have shape (N, {len(self.aps)}) for aps "
                             f"{self.aps}, got {vals.shape}")
        _require_bool(vals, "letters")
        return vals

    def _states(self, states: Any, n: int | None = None) -> np.ndarray:
        """``states`` as int64 ``(N,)``, each in ``0 .. n_states-1`` (``N = n`` if given)."""
        arr = np.asarray(states)
        if arr.dtype.kind not in "iu":
            raise TraceError(f"monitor states must be integers, got dtype {arr.dtype}")
        if arr.ndim != 1 or (n is not None and arr.shape[0] != n):
            want = "(N,)" if n is None else f"({n},), one per letter"
            raise TraceError(f"monitor states must have shape {want}, got {arr.shape}")
        bad = (arr < 0) | (arr >= self.n_states)
        if bad.any():
            raise TraceError(f"monitor state {arr[bad][0]} out of range: states are "
                             f"0..{self.n_states - 1}")
        return arr.astype(np.int64, copy=False)

    def verdict_at_end(self, states: np.ndarray, last_vals: np.ndarray) -> np.ndarray:
        """Codes ``(N,)`` int8 if the trace ended in ``states``; ``last_vals (N, n_ap)`` is the
        last letter read (lasso repeats it forever)."""
        letters = self._letters(last_vals)
        states = self._states(states, len(letters))
        t = self._tables
        if self.semantics == "finite":
            return np.where(t.accepting[states], SATISFIED, VIOLATED).astype(np.int8)
        if self.semantics == "rv":
            return rv_codes(t, states)
        cls, dst, color = self._classify(letters)
        loops = loop_accepts(dst, color)                                 # (C, n)
        return np.where(loops[cls, states], SATISFIED, VIOLATED).astype(np.int8)

    def dead(self, states: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: no continuation from these states can satisfy the formula."""
        return self._tables.dead[self._states(states)]

    # -- checking ----------------------------------------------------------------------------
    def check_batch(self, vals: np.ndarray, lengths: np.ndarray | None = None, *,
                    loops: np.ndarray | None = None, engine: Engine = "auto") -> BatchVerdict:
        """Check ``vals (B, T, n_ap)`` bool (columns in :attr:`aps` order); ``lengths (B,)``
        integers gives each trace's length (default T; steps beyond are ignored).

        ``loops (B,)`` integers (``lasso`` only): trace b is the infinite word ``u · v^ω`` with
        ``v`` its steps ``loops[b] .. lengths[b]-1``; ``-1`` is no loop (the last step repeats,
        as without ``loops``). Only bool valuations are read (TraceError naming the dtype
        otherwise): a float array is most likely points that were never labelled through a
        workspace.

        ``engine``: ``"compiled"`` walks each trace once with numba (verdict and deciding step
        in one pass, stopping at the first decided state; :mod:`ltlkit._monitor_kernel`),
        ``"numpy"`` runs the vectorized table gathers; both give identical results. Lassos
        with a loop and automata reading more than ``_monitor_kernel.MAX_BITS`` propositions
        always take the numpy path. ``"auto"`` (default) takes the compiled one once its
        kernel is loaded in the process, or for batches of :data:`AUTO_IMPORT_STEPS` steps,
        so small checks never pay numba's start-up.
        """
        if engine not in _ENGINES:
            raise ConfigError(f"engine must be one of {_ENGINES}, got {engine!r}")
        vals, lens = _batch(vals, lengths, self.aps)
        B, T = vals.shape[:2]
        loop_arr = self._loops(loops, lens)
        if loop_arr is None and self._compiled(engine, B * T):
            if vals.shape[2] in _monitor_kernel.WORD_COLUMNS:  # a word per letter
                codes, steps, decided = _monitor_kernel.run_words(
                    vals, lens, *_word_tables(self._tables, self.semantics,
                                              tuple(self._cols.tolist()), vals.shape[2]))
            else:
                codes, steps, decided = _monitor_kernel.run(vals, lens, *self._kernel_tables())
            return BatchVerdict(codes=codes, steps=steps, semantics=self.semantics,
                                lengths=lens, decided=decided)
        k = vals.shape[2]
        dst2 = None
        if k in (1, 2, 4) and T % 2 == 0 and vals.flags.c_contiguous:
            dst2, color = dense_successors(self._tables, tuple(self._cols.tolist()), k)
        if dst2 is not None and dst2.size * dst2.shape[0] <= 1 << 18:
            # two letters = 2k contiguous bytes = one pair code, read straight from memory
            pairs = letter_codes(vals.reshape(B, T // 2, 2 * k))          # (B, T/2)
            dst = dst2
            run = Run(dst, self.initial, pairs=pairs, bits=k,
                      open_=self._tables.undecided)
        else:
            cls, dst, color = self._classify(vals)                        # cls (B, T)
            run = Run(dst, self.initial, cls=cls, open_=self._tables.undecided)
        if lengths is None and T % run.block == 0:  # every trace ends at the last stored state
            final = run.states[-1]                                        # (B,)
        else:
            final = run.after(lens)                                       # (B,)
        t = self._tables
        if self.semantics == "finite":
            codes = np.where(t.accepting[final], SATISFIED, VIOLATED).astype(np.int8)
        elif self.semantics == "rv":
            codes = rv_codes(t, final)
        elif loop_arr is None:
            last = run.letter(lens - 1)
            stays = loop_accepts(dst, color)                             # (C, n)
            codes = np.where(stays[last, final], SATISFIED, VIOLATED).astype(np.int8)
        else:
            starts = np.where(loop_arr < 0, lens - 1, loop_arr)
            codes, laps, at = lasso_codes(run, dst, color, t.status, starts, lens)
        steps, decided = deciding_steps(t, run, final, codes, lens)
        if loop_arr is None:
            return BatchVerdict(codes=codes, steps=steps, semantics=self.semantics,
                                lengths=lens, decided=decided)
        later = ~decided & (at >= 0) & (loop_arr >= 0)  # certain only in a later lap
        return BatchVerdict(codes=codes, steps=np.where(later, at, steps),
                            semantics=self.semantics, lengths=lens, decided=decided | later,
                            loops=loop_arr, laps=np.where(later, laps, 0))

    def _compiled(self, engine: Engine, steps: int) -> bool:
        """Whether this batch runs on the compiled kernel (see :meth:`check_batch`)."""
        if engine == "numpy" or len(self._tables.aps) > _monitor_kernel.MAX_BITS:
            return False
        if engine == "compiled":
            if not _monitor_kernel.available():
                raise MissingDependencyError("numba", alternative="use engine='numpy'")
            return True
        if not steps or not _monitor_kernel.available():
            return False
        return steps >= (AUTO_LOADED_STEPS if _monitor_kernel.loaded() else AUTO_IMPORT_STEPS)

    def _kernel_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
        """``cols, dst, status, end, initial`` for :func:`ltlkit._monitor_kernel.run`."""
        return _kernel_tables(self._tables, self.semantics, tuple(self._cols.tolist()))

    def _loops(self, loops: Any, lens: np.ndarray) -> np.ndarray | None:
        """``loops`` as int64 ``(B,)`` in ``-1 .. lens-1``, or None when no trace has one;
        TraceError for bad values, and for a loop under ``finite`` / ``rv``."""
        if loops is None:
            return None
        arr = np.asarray(loops)
        B = lens.shape[0]
        if arr.dtype.kind not in "iu" or arr.shape != (B,):
            raise TraceError(f"loops must be integers of shape ({B},) (-1: no loop), got "
                             f"dtype {arr.dtype}, shape {arr.shape}")
        arr = arr.astype(np.int64)
        bad = np.flatnonzero((arr < -1) | (arr >= lens))
        if bad.size:
            b = int(bad[0])
            raise TraceError(f"trace {b}: loop {arr[b]} is not a step of the trace (0.."
                             f"{lens[b] - 1}, or -1 for no loop)")
        if not (arr >= 0).any():
            return None
        if self.semantics != "lasso":
            b = int(np.flatnonzero(arr >= 0)[0])
            raise TraceError(loop_refused(self.semantics, int(arr[b]),
                                           f"trace {b}" if B > 1 else "the trace"))
        return arr

    def check(self, trace: Any, *, strict: bool = False, loop: int | None = None) -> Verdict:
        """Check one trace: a Trace, a list of lists of true propositions, or an array
        ``(T, n_ap)`` bool in :attr:`aps` order. Propositions a trace does not mention are
        false throughout. A Trace brings its own loop; ``loop`` gives one to an array or a
        list (a Trace with another loop raises TraceError).

        Propositions a trace mentions that are not among :attr:`aps` are ignored with a logged
        warning (a likely typo), or raise :class:`~ltlkit.errors.TraceError` when ``strict``.
        """
        vals, points, loop = self._valuations(trace, strict=strict, loop=loop)
        where = None
        if points is not None:
            def where(step: int) -> str:
                return f"step {step} at ({', '.join(f'{v:.2f}' for v in points[step])})"
        return self._verdict(vals, where, loop)

    # -- internals ---------------------------------------------------------------------------
    def _valuations(self, trace: Any, *, strict: bool = False, loop: int | None = None
                    ) -> tuple[np.ndarray, np.ndarray | None, int | None]:
        """Valuations ``(T, n_ap)`` in :attr:`aps` order, the points (if any) and the loop."""
        from ltlkit.trajectory import Trace

        if isinstance(trace, Trace):
            if loop is not None and trace.loop != loop:
                raise TraceError(f"loop={loop} given for a trace whose loop is {trace.loop}")
            loop = trace.loop
        vals, points = self._columns(trace, strict=strict)
        if loop is not None:
            from ltlkit.trajectory import check_loop

            loop = check_loop(loop, vals.shape[0], TraceError)
        return vals, points, loop

    def _columns(self, trace: Any, *,
                 strict: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        from ltlkit.trajectory import Trace

        if isinstance(trace, np.ndarray):
            if trace.ndim != 2 or trace.shape[1] != len(self.aps):
                raise TraceError(f"valuations must have shape (T, {len(self.aps)}) for aps "
                                 f"{self.aps}, got {trace.shape}")
            if trace.shape[0] == 0:
                raise TraceError("empty trace: no steps")
            _require_bool(trace, "valuations")
            return trace, None
        if not isinstance(trace, Trace):
            if isinstance(trace, (str, bytes)) or not isinstance(trace, Sequence):
                raise TraceError(f"expected a Trace, an array or a list of lists of true "
                                 f"propositions, got {type(trace).__name__}")
            trace = Trace.from_sets([_step_items(s, t) for t, s in enumerate(trace)])
        message = unknown_aps_message(trace, self.aps, self.formula, strict=strict)
        if message is not None:
            if strict:
                raise TraceError(message)
            log.warning("%s", message)
        return trace.columns(self.aps), trace.points  # propositions it lacks are false

    def _verdict(self, vals: np.ndarray, where: Any = None, loop: int | None = None) -> Verdict:
        loops = None if loop is None else np.array([loop], dtype=np.int64)
        batch = self.check_batch(vals[None], loops=loops)
        code, step = int(batch.codes[0]), int(batch.steps[0])
        lap = int(batch.laps[0]) if batch.laps.size else 0
        T = vals.shape[0]
        valuation = frozenset(a for a, v in zip(self.aps, vals[step], strict=True) if v)
        at = f"step {step}" if where is None else where(step)
        from ltlkit._spot.automata import uses_next

        note = self.semantics == "finite" and uses_next(self.formula)
        reason = _reason(self.semantics, code, bool(batch.decided[0]), at, valuation,
                         self.formula, note_next=note, loop=loop, length=T, step=step, lap=lap)
        return Verdict(verdict=_NAMES[code], semantics=self.semantics, step=step,
                       valuation=valuation, reason=reason, formula=self.formula, length=T,
                       loop=loop, lap=lap)

    def _classify(self, vals: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Letter classes ``(...)`` of ``vals (..., n_ap)`` and successor tables ``(C, n)``.

        When the monitor has, or the automaton reads, at most ``_DENSE_APS`` propositions a
        letter's class is its bit code over those columns and the tables cover all their
        letters (built once); beyond, classes are the distinct combinations of guard values
        among the letters present (never a table of 2^n letters).
        """
        t = self._tables
        k = vals.shape[-1]
        if k <= _DENSE_APS:
            dst, color = dense_successors(t, tuple(self._cols.tolist()), k)
            return letter_codes(vals), dst, color
        used = vals[..., self._cols]                                      # (..., m)
        m = used.shape[-1]
        if m <= _DENSE_APS:  # few propositions read: codes over those columns only
            dst, color = dense_successors(t, tuple(range(m)), m)
            return letter_codes(np.ascontiguousarray(used)), dst, color
        flat = used.reshape(-1, m)                                        # (N, m)
        if m <= 64:
            codes, inverse = np.unique(letter_codes(flat).astype(np.uint64),
                                       return_inverse=True)
            letters = ((codes[:, None] >> np.arange(m, dtype=np.uint64)) & 1).astype(bool)
        else:
            letters, inverse = np.unique(flat, axis=0, return_inverse=True)
        truth = t.guards_on(letters)                                      # (G, U)
        packed = np.packbits(truth, axis=0)                               # (G/8, U)
        _, rep, cls_of_letter = np.unique(packed.T, axis=0, return_index=True,
                                          return_inverse=True)
        dst, color = t.successors(truth[:, rep])                          # (C, n)
        cls = cls_of_letter.reshape(-1)[inverse.reshape(-1)]
        return cls.reshape(used.shape[:-1]), dst, color


def _batch(vals: Any, lengths: Any, aps: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """``vals (B, T, len(aps))`` bool and ``lengths`` as int64 ``(B,)`` (default T), or
    TraceError naming what is wrong."""
    vals = np.asarray(vals)
    if vals.ndim != 3 or vals.shape[2] != len(aps):
        raise TraceError(f"valuations must have shape (B, T, {len(aps)}) for aps "
                         f"{list(aps)}, got {vals.shape}")
    _require_bool(vals, "valuations")
    B, T = vals.shape[:2]
    lens = np.full(B, T, dtype=np.int64) if lengths is None else np.asarray(lengths)
    if lengths is not None and (lens.dtype.kind not in "iu" or lens.shape != (B,)
                                or (B and (lens.min() < 1 or lens.max() > T))):
        raise TraceError(f"lengths must be integers of shape ({B},) with values in 1..{T}, "
                         f"got dtype {lens.dtype}, shape {lens.shape}")
    return vals, lens.astype(np.int64, copy=False)


def satisfied_batch(formula: Any, vals: np.ndarray, lengths: np.ndarray | None = None, *,
                    aps: Sequence[str] | None = None,
                    engine: DirectEngine = "auto") -> np.ndarray:
    """``(B,)`` bool: which traces of ``vals (B, T, n_ap)`` bool satisfy ``formula`` under the
    ``finite`` (LTLf) semantics; ``lengths`` and ``aps`` as for :class:`Monitor` and
    :meth:`Monitor.check_batch` (columns follow ``aps``, default the formula's propositions
    sorted).

    Verdicts only, for when no deciding step or reason is wanted: ``engine="direct"``
    evaluates the formula over the batch with no automaton (:mod:`ltlkit._spot.ltlf_eval`:
    numpy work ``O(|formula| · B · T)``, nothing translated), ``"automaton"`` is
    ``Monitor(formula, aps=aps).check_batch(vals, lengths).satisfied`` (Spot translation
    once per formula and process, then a table walk whose per-step cost does not grow with the
    formula). ``"auto"`` (default) evaluates directly up to :data:`DIRECT_MAX_WORK` node-steps
    (``B · T · |formula|``, the measured break-even: ``benchmarks/monitor.py
    --break-even``) and takes the automaton past it: checking a few traces of a formula
    costs about what parsing it does. A :class:`Monitor` already built for the formula is
    cheaper still: call its :meth:`~Monitor.check_batch`.
    Both give identical verdicts (tested against each other and Spot). Raises as
    :class:`Monitor` and :meth:`Monitor.check_batch` do.
    """
    if engine not in _DIRECT_ENGINES:
        raise ConfigError(f"engine must be one of {_DIRECT_ENGINES}, got {engine!r}")
    from ltlkit._spot.ltlf_eval import program, run

    text = _formula_text(formula)
    prog = program(text)
    names = monitor_aps(text, prog.aps, None if aps is None else tuple(aps))
    vals, lens = _batch(vals, lengths, names)
    B, T = vals.shape[:2]
    if engine == "auto":
        engine = "automaton" if B * T * len(prog.code) > DIRECT_MAX_WORK else "direct"
    if engine == "automaton":
        return Monitor(text, aps=names).check_batch(vals, lens).satisfied
    if not B:
        return np.zeros(0, dtype=bool)
    cols = [names.index(a) for a in prog.aps]
    alive = np.arange(T)[None, :] < lens[:, None]
    return run(prog, vals[:, :, cols], alive)


def _formula_text(formula: Any) -> str:
    """The text of a formula given as text, a Formula or an AST node (FormulaError else)."""
    if isinstance(formula, str):
        return formula
    from ltlkit.formula import Formula  # the Lark grammar: loaded only for non-text formulas

    return Formula.coerce(formula).text


def _require_bool(vals: np.ndarray, what: str) -> None:
    """TraceError unless ``vals`` is a bool array (no silent cast of floats, NaN, objects)."""
    if vals.dtype != np.bool_:
        hint = (" (points? label them through a workspace first: Workspace.label)"
                if vals.dtype.kind in "fc" else "")
        raise TraceError(f"{what} must be a bool array, got dtype {vals.dtype} with shape "
                         f"{vals.shape}{hint}")


def _step_items(step: Any, t: int) -> list[str]:
    if isinstance(step, str) or not isinstance(step, (Sequence, set, frozenset)):
        raise TraceError(f"step {t}: expected a list of propositions, got {step!r}")
    return list(step)


def check(formula: Any, trajectory_or_trace: Any, workspace: Workspace | str | None = None,
          semantics: Semantics = "finite", *, strict: bool = False,
          loop: int | None = None) -> Verdict:
    """Check one trajectory (labelled through ``workspace``, default the kitchen) or trace.

    ``trajectory_or_trace``: a :class:`Trajectory`, float points ``(T, d)`` (with a
    workspace), a :class:`Trace`, boolean valuations ``(T, n_ap)``, or a list of lists of
    true propositions. A Trajectory or Trace brings its loop; ``loop`` gives one to points,
    valuations or lists (``lasso`` only, see the module docstring).

    With a workspace every proposition of the formula must be one of its propositions
    (FormulaError otherwise, catching typos); in a bare trace, unmentioned ones are false, and
    propositions the trace mentions but the formula does not use are ignored with a logged
    warning, or raise :class:`~ltlkit.errors.TraceError` when ``strict`` (see
    :func:`unknown_aps_message`).
    """
    from ltlkit.trajectory import Trace, Trajectory

    data = trajectory_or_trace
    ws = None
    points = None
    if workspace is not None and isinstance(data, np.ndarray) and data.dtype.kind == "f":
        data = Trajectory(data)  # float points (T, d) with a workspace: a trajectory
    if isinstance(data, Trajectory):
        from ltlkit.workspace import Workspace

        if loop is not None and data.loop != loop:
            raise TraceError(f"loop={loop} given for a trajectory whose loop is {data.loop}")
        loop = data.loop
        ws = Workspace.resolve(workspace)
        points = data.points
        data = ws.label(points)  # (T, n_ap) in ws.aps order, the monitor's (no Trace copy)
    elif workspace is not None and isinstance(data, Trace) and data.points is not None:
        from ltlkit.workspace import Workspace

        ws = Workspace.resolve(workspace)
    aps = ws.aps if ws is not None else None
    try:
        monitor = Monitor(formula, semantics, aps=aps)
    except FormulaError as exc:
        if ws is None:
            raise
        raise FormulaError(f"{exc} (workspace {ws.name!r})") from None
    vals, trace_points, loop = monitor._valuations(data, strict=strict, loop=loop)
    points = trace_points if points is None else points
    where = None
    if ws is not None and points is not None:
        def where(step: int) -> str:
            return f"step {step}, {ws.describe(points[step])}"
    return monitor._verdict(vals, where, loop)
