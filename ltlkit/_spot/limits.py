"""Limits on the work ltlkit hands to Spot, and the forked runner that enforces the time limit.

Spot's C++ cannot be interrupted from Python and some of its algorithms are exponential in the
formula (``spot.mp_class`` on ``F p0 & ... & F p11`` needs the 2^12-state automaton), so every
call that can blow up runs under :func:`run_limited`. Its parser and printer recurse once per
nested operator and crash the interpreter (a segmentation fault, not an exception) past about
30,000 levels; :func:`check_text` refuses text long enough to get there before Spot sees it.

This module does not import Spot, so :mod:`ltlkit.formula` can share :data:`MAX_TEXT_LENGTH`.
"""
from __future__ import annotations

import os
import select
import signal
import time
from collections.abc import Callable

from ltlkit.errors import FormulaError, TranslationError

__all__ = ["IN_PROCESS_LENGTH", "MAX_LENGTH", "MAX_TEXT_LENGTH", "TIME_LIMIT", "check_text",
           "run_limited"]

#: formula text longer than this (characters) is refused before it is parsed: real
#: specifications are a few hundred characters, and Spot crashes on ~30,000 nested operators
MAX_TEXT_LENGTH = 10_000
#: formulas larger than this (Spot's length: nodes of the syntax tree) are not translated nor
#: classified
MAX_LENGTH = 400
#: seconds Spot may spend on one translation or classification before TranslationError
TIME_LIMIT = 10.0
#: formulas up to this length run in-process (no fork, no time limit needed)
IN_PROCESS_LENGTH = 20


def check_text(text: str) -> None:
    """FormulaError when ``text`` is longer than :data:`MAX_TEXT_LENGTH` characters."""
    if len(text) > MAX_TEXT_LENGTH:
        raise FormulaError(f"formula text too long: {len(text):,} characters (limit "
                           f"MAX_TEXT_LENGTH = {MAX_TEXT_LENGTH:,})")


def run_limited(work: Callable[[], bytes], what: str, time_limit: float, *,
                in_process: bool = False) -> bytes:
    """``work()`` under a wall-clock limit of ``time_limit`` seconds.

    On POSIX ``work`` runs in a forked child that is killed at the deadline, and its result
    comes back as bytes; an exception in the child comes back as TranslationError with the
    same message. ``in_process`` (a call known to be quick) or no ``os.fork`` (Windows): it
    runs here, size limits only. ``what`` names the job in the time-out message.
    """
    if in_process or not hasattr(os, "fork"):
        return work()
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:  # child: work, send "ok\n<bytes>" or "error\n<message>", exit at once
        os.close(read_fd)
        try:
            payload = b"ok\n" + work()
        except BaseException as exc:  # reported to the parent as text
            payload = b"error\n" + str(exc).encode()
        with os.fdopen(write_fd, "wb") as pipe:
            pipe.write(payload)
        os._exit(0)
    os.close(write_fd)
    chunks: list[bytes] = []
    deadline = time.monotonic() + time_limit
    try:
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([read_fd], [], [], left)[0]:
                raise TranslationError(f"Spot did not {what} within {time_limit:g} s "
                                       "(time limit)")
            data = os.read(read_fd, 1 << 16)
            if not data:
                break
            chunks.append(data)
    finally:
        os.close(read_fd)
        os.kill(pid, signal.SIGKILL)  # harmless if it has already exited (not yet reaped)
        os.waitpid(pid, 0)
    status, _, body = b"".join(chunks).partition(b"\n")
    if status != b"ok":
        raise TranslationError(body.decode() or f"Spot failed to {what}")
    return body
