"""Progress of long loops: a bar on a terminal, a few plain lines anywhere else.

:func:`progress` wraps a loop (an iterable, or ``update`` calls). When ``sys.stderr`` is a
terminal it draws a tqdm bar there, gone when the loop ends. Anywhere else (a pipe, a log file,
CI) it draws no bar and writes no carriage return: it logs, on the ``ltlkit.progress`` logger
at INFO, a start line, at most one line per tenth of the loop and no closer than
:data:`MIN_INTERVAL` seconds apart, and an end line with the count, the time and the postfix
(e.g. the loss). A loop run once per epoch can keep only its end line (``start_line=False``):
one line per epoch.

Library code only logs these lines; the CLI shows them on stderr with :func:`progress_lines`.
"""
from __future__ import annotations

import contextlib
import logging
import sys
import time
from collections.abc import Iterable, Iterator
from typing import Any, Generic, TextIO, TypeVar

from ltlkit.errors import ConfigError

__all__ = ["MIN_INTERVAL", "Progress", "bars_enabled", "progress", "progress_lines"]

log = logging.getLogger("ltlkit.progress")

#: the least time, in seconds, between two lines in the middle of a loop (no terminal)
MIN_INTERVAL = 10.0
_STEPS = 10  # at most one middle line per tenth of the loop

T = TypeVar("T")


def bars_enabled(enabled: bool = True) -> bool:
    """Whether a progress bar may be drawn: ``enabled`` and ``sys.stderr`` is a terminal."""
    if not enabled:
        return False
    try:
        return bool(sys.stderr.isatty())
    except (AttributeError, ValueError):  # no stderr, or a closed one
        return False


def _plural(unit: str, n: int) -> str:
    if unit == "it":
        return "item" if n == 1 else "items"
    if n == 1:
        return unit
    return unit + ("es" if unit.endswith(("s", "sh", "ch", "x")) else "s")


class Progress(Generic[T]):
    """One loop's progress (made by :func:`progress`): iterate over it, or call
    :meth:`update` and then :meth:`close` (or use it as a context manager)."""

    def __init__(self, iterable: Iterable[T] | None, *, total: int | None, desc: str,
                 unit: str, enabled: bool, start_line: bool, leave: bool) -> None:
        if total is None and iterable is not None:
            with contextlib.suppress(TypeError):
                total = len(iterable)  # type: ignore[arg-type]
        self.iterable = iterable
        self.total = total
        self.desc = desc
        self.unit = unit
        self.n = 0
        self.postfix: dict[str, Any] = {}
        self._bar: Any = None
        self._lines = enabled and not bars_enabled()
        self._closed = not enabled
        self._t0 = self._last = time.perf_counter()
        self._step = 0  # tenths of the loop reported so far (or middle lines, without total)
        if enabled and not self._lines:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, unit=unit, leave=leave, file=sys.stderr,
                             dynamic_ncols=True)
        elif self._lines and start_line:
            count = f"{total} {_plural(unit, total)}" if total is not None else "..."
            log.info("%s: started (%s)", desc, count)

    @property
    def is_bar(self) -> bool:
        """Whether a tqdm bar is drawn (write other stderr/stdout lines with ``tqdm.write``)."""
        return self._bar is not None

    def __iter__(self) -> Iterator[T]:
        if self.iterable is None:
            raise ConfigError("this Progress has no iterable; call update() instead")
        try:
            for item in self.iterable:
                yield item
                self.update()
        finally:
            self.close()

    def __enter__(self) -> Progress[T]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def update(self, n: int = 1) -> None:
        """``n`` more items done."""
        self.n += n
        if self._bar is not None:
            self._bar.update(n)
        elif self._lines and not self._closed:
            self._middle_line()

    def set_postfix(self, **values: Any) -> None:
        """Values shown beside the count (the bar's postfix; the end line's, in a log)."""
        self.postfix.update(values)
        if self._bar is not None:
            self._bar.set_postfix(self.postfix, refresh=False)

    def close(self) -> None:
        """End the loop: remove the bar, or log the end line (once)."""
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.close()
            return
        seconds = time.perf_counter() - self._t0
        done = self.total is None or self.n >= self.total
        count = f"{self.n} {_plural(self.unit, self.n)}" if done else \
            f"stopped at {self.n}/{self.total} {_plural(self.unit, self.total or 0)}"
        log.info("%s: %s in %.1f s%s", self.desc, count, seconds, self._postfix_text())

    def _postfix_text(self) -> str:
        return "".join(f", {k}={v}" for k, v in self.postfix.items())

    def _middle_line(self) -> None:
        now = time.perf_counter()
        if now - self._last < MIN_INTERVAL or (self.total is not None and self.n >= self.total):
            return  # too soon, or the end line comes next
        if self.total:
            step = min(self.n * _STEPS // self.total, _STEPS - 1)
            if step <= self._step:
                return
            self._step = step
            where = f"{self.n}/{self.total} {_plural(self.unit, self.total)}"
        else:
            if self._step >= _STEPS - 1:
                return
            self._step += 1
            where = f"{self.n} {_plural(self.unit, self.n)}"
        self._last = now
        log.info("%s: %s, %.0f s%s", self.desc, where, now - self._t0, self._postfix_text())


def progress(iterable: Iterable[T] | None = None, *, total: int | None = None, desc: str = "",
             unit: str = "it", enabled: bool = True, start_line: bool = True,
             leave: bool = False) -> Progress[T]:
    """Progress of a loop over ``iterable`` (or of ``update`` calls up to ``total``).

    On a terminal a tqdm bar on stderr (kept after the loop with ``leave``); elsewhere a few
    INFO lines on the ``ltlkit.progress`` logger (see the module docstring; ``start_line=False``
    keeps only the end line). ``enabled=False`` shows and logs nothing.
    """
    return Progress(iterable, total=total, desc=desc, unit=unit, enabled=enabled,
                    start_line=start_line, leave=leave)


class _StderrLines(logging.StreamHandler):  # type: ignore[type-arg]
    """Plain lines on the ``sys.stderr`` of the moment (tests and the CLI replace it)."""

    def __init__(self, stream: TextIO | None) -> None:
        super().__init__(stream or sys.stderr)
        self._fixed = stream is not None
        self.setFormatter(logging.Formatter("%(message)s"))

    def emit(self, record: logging.LogRecord) -> None:
        if not self._fixed:
            self.stream = sys.stderr
        super().emit(record)


@contextlib.contextmanager
def progress_lines(stream: TextIO | None = None) -> Iterator[None]:
    """While inside, show the progress lines of :func:`progress` (logged where no bar is
    drawn) as plain lines on ``stream`` (default: ``sys.stderr``). For the CLI."""
    handler = _StderrLines(stream)
    level, propagate = log.level, log.propagate
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False  # not twice when the root logger also shows INFO (-v)
    try:
        yield
    finally:
        log.removeHandler(handler)
        log.setLevel(level)
        log.propagate = propagate
