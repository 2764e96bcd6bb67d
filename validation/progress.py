"""Progress on stderr: one mechanism for every command, quiet with ``-q``, more with ``-v``.

Progress is logged on the ``wingman`` logger: INFO for what a person following a long command
wants (what starts, the tasks, runs and margin points as they finish, with the elapsed time and
an ETA, a line at most every :data:`LINE_EVERY_S`), DEBUG for the detail ``-v`` adds (every
item's line). The command line sets the level (:func:`configure`); a library user gets
Python's default (nothing below WARNING) unless they configure the logger themselves.
:class:`Progress` draws a bar on a terminal and writes plain lines otherwise, at most one per
:data:`LINE_EVERY_S` unless ``-v``. Errors are not progress: the command line prints them itself.
"""

from __future__ import annotations

import logging
import sys
import time
from typing import Any

LOGGER = "wingman"
LEVELS = {0: logging.WARNING, 1: logging.INFO, 2: logging.DEBUG}
LINE_EVERY_S = 2.0  # plain lines (not a terminal): at most one per this, the last one always


class _Stderr(logging.Handler):
    """Writes to whatever ``sys.stderr`` is when a record comes (pytest swaps it per test)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            sys.stderr.write(self.format(record) + "\n")
            sys.stderr.flush()
        except Exception:
            self.handleError(record)


def logger() -> logging.Logger:
    """The ``wingman`` logger that carries progress."""
    return logging.getLogger(LOGGER)


def configure(verbosity: int) -> None:
    """Progress on stderr at ``verbosity`` 0 (``-q``: warnings only), 1 (default) or 2 (``-v``)."""
    log = logger()
    log.handlers[:] = [_Stderr()]
    log.setLevel(LEVELS[max(0, min(2, verbosity))])
    log.propagate = False


def info(text: str) -> None:
    """A progress line (what starts, what was written)."""
    logger().info(text)


def _clock(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


class Progress:
    """Progress of ``total`` items (tasks, runs, sweep points) of one command.

    On a terminal a bar (tqdm) with the last item's text beside it; otherwise a line per item,
    ``[done/total] text  elapsed E, ETA R``, at most one per :data:`LINE_EVERY_S` at the
    default level and every one with ``-v``. The ETA is the rate so far times what is left,
    shown once a tenth of the items (at least three) are done.

    Parameters
    ----------
    total : int
        How many items.
    unit : str
        What an item is (``task``, ``run``).
    shown : bool, optional
        False: count, show nothing (a caller that reports progress its own way).
    """

    def __init__(self, total: int, unit: str, shown: bool = True) -> None:
        self.total, self.unit, self.done, self.shown = total, unit, 0, shown
        self._log = logger()
        self._start = self._last = time.perf_counter()
        self._bar = None
        if shown and self._log.isEnabledFor(logging.INFO) and sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit=unit, file=sys.stderr, leave=False)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def eta_s(self) -> float | None:
        """Seconds left at the rate so far, or None while too few items are done to tell."""
        if self.done < max(3, self.total / 10) or self.done >= self.total:
            return None if self.done < self.total else 0.0
        elapsed = time.perf_counter() - self._start
        return elapsed / self.done * (self.total - self.done)

    def step(self, text: str = "", n: int = 1) -> None:
        """``n`` more items done; ``text`` says what the last one was."""
        self.done += n
        now = time.perf_counter()
        if self._bar is not None:
            self._bar.update(n)
            self._bar.set_postfix_str(text[:60], refresh=False)
            if self._log.isEnabledFor(logging.DEBUG):
                self._bar.write(text, file=sys.stderr)
            return
        if not (self.shown and self._log.isEnabledFor(logging.INFO)):
            return
        last = self.done >= self.total
        if not (last or self._log.isEnabledFor(logging.DEBUG) or now - self._last >= LINE_EVERY_S):
            return
        self._last = now
        eta = self.eta_s()
        left = "ETA -" if eta is None else f"ETA {_clock(eta)}"
        self._log.info(
            f"[{self.done}/{self.total}] {text}  elapsed {_clock(now - self._start)}, {left}"
        )

    def close(self) -> None:
        """End the bar (a terminal's line is cleared; plain lines need nothing)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
