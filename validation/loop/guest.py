"""The boundary with users' code: a formation law is a guest of the loop.

The loop trusts nothing a law does. :class:`LawGuard` is the one place where a law's code runs
(its module's import, its factory, every step), and it makes four promises:

* **commands are checked at every step**: an ``(R, N, 3)`` float array, or the run stops with
  bad input (exit 2) naming the law, the step and what was wrong; the loop keeps its own copy,
  so a law that changes the array it returned later changes nothing;
* **inputs are read-only**: the law receives read-only views of ``x``, ``xhat``, ``rho`` and
  of every message array; a write is bad input naming the array it wrote;
* **stdout stays the loop's**: while law code runs, whatever it prints (from Python or from C,
  file descriptor 1) goes to stderr, so ``--json`` stays one object;
* **time is bounded**: the law's code may take ``controller.law_timeout_s`` in total over one
  simulation (:class:`LawTimeout` when it takes more, naming the step).

A Python thread cannot be killed, so the time budget is enforced in two ways. Every call is
timed (``perf_counter`` around it: exact, and checked when the call returns, which catches a
law that is slow at every step). A law that never returns is interrupted. In the main thread
(the command line, and each worker process of a local pool, which runs its tasks there) a
kernel interval timer (``setitimer``), armed for the budget left at each call, sends
``SIGALRM`` every :data:`ALARM_REPEAT_S` once the budget is spent; it needs no other thread, so
it also stops C code that holds the interpreter but checks for signals (a backtracking regular
expression, ``time.sleep``, a blocking read). In any other thread (a Dask worker) a watchdog
thread raises an asynchronous exception, which takes effect at the law's next Python
instruction. A law that still does not return :data:`GRACE_S` after the first interruption
(it swallowed it) ends the process with exit code 2 and the same one-line message: in a local
pool the batch records the runs of that worker as failed and goes on. C code that never checks
for signals (where Ctrl-C would not work either) cannot be stopped from inside the process.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from wingman.controllers.laws import LawInput, Messages
from wingman.validation.loop.scenario import ScenarioError

GRACE_S = 2.0  # after an interruption, how long a law has to give control back
ALARM_REPEAT_S = 0.2  # once the budget is spent, how often the law is interrupted again
STUCK_EXIT_CODE = 2  # the exit code of a process whose law would not give control back


class LawFault(ScenarioError):
    """A law broke the interface (bad input, exit 2); the message names the law and the step.

    Attributes
    ----------
    step : int or None
        The control step, or None while the law was being built.
    reason : str
        ``law`` (a bad command, a raise, a write into an input) or ``law_timeout``.
    """

    def __init__(self, message: str, step: int | None, reason: str = "law") -> None:
        super().__init__(message)
        self.step, self.reason = step, reason


class LawTimeout(LawFault):
    """The law's code took more than its time budget (``controller.law_timeout_s``)."""

    def __init__(self, message: str, step: int | None) -> None:
        super().__init__(message, step, "law_timeout")


class _Overrun(BaseException):
    """Raised inside a law that overran its budget.

    A BaseException, so that an ``except Exception`` in the law does not swallow it.
    """


def read_only(array: np.ndarray) -> np.ndarray:
    """A read-only copy of ``array``: the law's writes are an error, and cannot reach the loop.

    A copy rather than a view: a view's ``setflags(write=True)`` (or its ``.base``) would
    reach the loop's own array; a copy owns its data, so even then only the copy changes.
    """
    copy = np.array(array, copy=True)
    copy.flags.writeable = False
    return copy


INPUT_ARRAYS = ("x", "xhat", "rho")
MESSAGE_ARRAYS = ("rho", "x", "available", "age_s")


def _views(step: LawInput, view: Callable[[np.ndarray], np.ndarray]) -> LawInput:
    m = step.messages
    messages = Messages(*(view(np.asarray(getattr(m, a))) for a in MESSAGE_ARRAYS))
    return LawInput(step.k, step.t_s, *(view(getattr(step, a)) for a in INPUT_ARRAYS), messages)


def _arrays(step: LawInput) -> dict[str, np.ndarray]:
    named = {f"step.{a}": getattr(step, a) for a in INPUT_ARRAYS}
    named.update({f"step.messages.{a}": getattr(step.messages, a) for a in MESSAGE_ARRAYS})
    return named


def _text(exc: BaseException) -> str:
    """An exception's message, even when its ``__str__`` raises (a law's own exception)."""
    try:
        return str(exc)
    except Exception:
        return f"its message could not be formed: {type(exc).__name__}.__str__ raised"


def describe_command(u: Any) -> str:
    """What a law returned, in a few words (for the error message)."""
    if isinstance(u, np.ndarray):
        return f"{type(u).__name__} of shape {u.shape} and dtype {u.dtype}"
    return type(u).__name__


def command_problem(u: Any, n_runs: int, n: int) -> str | None:
    """Why ``u`` is not an ``(R, N, 3)`` float command, or None when it is one."""
    if isinstance(u, np.ndarray) and u.shape == (n_runs, n, 3) and u.dtype.kind == "f":
        return None
    return f"returned {describe_command(u)}, not a float array of shape ({n_runs}, {n}, 3)"


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def stdout_to_stderr() -> Iterator[None]:
    """Send what is written to stdout, by Python or by C code (fd 1), to stderr meanwhile.

    Only in the main thread: stdout is one per process, and another thread's batch (a Dask
    worker) has no stdout contract to keep.
    """
    if not _main_thread():
        yield
        return
    with contextlib.suppress(Exception):
        sys.stdout.flush()
    try:
        saved = os.dup(1)
        os.dup2(2, 1)
    except OSError:  # no file descriptor 1 or 2 (a daemon): the Python level only
        saved = None
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        if saved is not None:
            os.dup2(saved, 1)
            os.close(saved)


def _genuine_interrupt(exc: BaseException) -> bool:
    """Whether a KeyboardInterrupt came from the keyboard rather than from the law itself.

    The command line turns SIGINT into its own exception, so there a KeyboardInterrupt can only
    be the law's; a library user's Ctrl-C (Python's default handler) is theirs to keep.
    """
    return (
        isinstance(exc, KeyboardInterrupt)
        and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )


class LawGuard:
    """The one place a law's code runs: checked commands, read-only inputs, quiet, timed.

    Use as a context manager around everything a simulation asks of its law::

        with LawGuard(label, timeout_s) as guard:
            law = guard.build(lambda: build_law(name, setup))
            u = guard.step(law, step_input, n_runs, n)

    Parameters
    ----------
    label : str
        How messages name the law, e.g. ``"paper: controller.law 'mine:factory'"``.
    timeout_s : float
        The law's time budget over the simulation (s).
    """

    def __init__(self, label: str, timeout_s: float) -> None:
        self.label, self.timeout_s = label, float(timeout_s)
        self.spent_s = 0.0
        self._since: float | None = None  # perf_counter() when the running call started
        self._step: int | None = None
        self._fired: float | None = None
        self._stop = threading.Event()
        self._thread = threading.current_thread()
        self._watchdog: threading.Thread | None = None
        self._alarm: Any = None
        self._quiet: contextlib.ExitStack | None = None

    # -- the context: stdout redirected, the watchdog running ----------------------------------

    def __enter__(self) -> LawGuard:
        self._quiet = contextlib.ExitStack()
        self._quiet.enter_context(stdout_to_stderr())
        if _main_thread():
            self._alarm = signal.signal(signal.SIGALRM, self._on_alarm) or signal.SIG_DFL
        else:
            self._watchdog = threading.Thread(target=self._watch, name="wingman-law-watchdog")
            self._watchdog.daemon = True
            self._watchdog.start()
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        self._stop.set()
        self._since = None
        if self._watchdog is not None:
            self._watchdog.join()
        if self._alarm is not None:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self._alarm or signal.SIG_DFL)
        elif self._fired is not None:  # an asynchronous exception may still be pending
            ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._thread.ident), None)
        if self._quiet is not None:
            self._quiet.close()
        if isinstance(exc, _Overrun):  # it landed just outside a call: the same timeout
            raise self._timeout() from None
        return False

    # -- running the law's code ----------------------------------------------------------------

    def build(self, make: Callable[[], Any]) -> Any:
        """Run ``make()`` (import and factory of the law) under the budget."""
        return self._timed(None, make)

    def step(self, law: Callable, step: LawInput, n_runs: int, n: int) -> np.ndarray:
        """One control step: the law's command, checked, as the loop's own float64 array.

        Raises
        ------
        LawFault
            If the law raises, writes into an input or returns anything but an ``(R, N, 3)``
            float array.
        LawTimeout
            If its code has now taken more than the budget.
        """
        guarded = _views(step, read_only)
        try:
            u = self._timed(step.k, lambda: law(guarded))
        except LawFault:
            raise
        except BaseException as exc:
            if not isinstance(exc, Exception | SystemExit | KeyboardInterrupt):
                raise  # an interrupt of the command line, or the interpreter's own exit
            if _genuine_interrupt(exc):
                raise
            if isinstance(exc, ValueError) and "read-only" in _text(exc):
                raise LawFault(
                    f"{self.label} wrote into {self._written(law, step, exc)} at step "
                    f"{step.k}: its inputs are read-only (copy an array before changing it)",
                    step.k,
                ) from None
            raise LawFault(
                f"{self.label} raised {type(exc).__name__} at step {step.k} ({_text(exc)})",
                step.k,
            ) from None
        problem = command_problem(u, n_runs, n)
        if problem is not None:
            raise LawFault(f"{self.label} {problem} at step {step.k}", step.k)
        return np.array(u, dtype=np.float64)

    def _written(self, law: Callable, step: LawInput, exc: BaseException) -> str:
        """Which input a law wrote into: it runs once more on writable copies, compared after.

        Falls back to the line of the law that wrote, when the copies tell nothing.
        """
        copies = _views(step, np.copy)
        with contextlib.suppress(Exception):
            self._timed(step.k, lambda: law(copies))
        before, after = _arrays(step), _arrays(copies)
        changed = [
            name
            for name in before
            if before[name].shape != after[name].shape
            or not np.array_equal(before[name], after[name], equal_nan=True)
        ]
        if changed:
            return " and ".join(changed)
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        where = f"{os.path.basename(frame.filename)}:{frame.lineno}"
        return f"a read-only input ({where}: {frame.line})"

    def _timed(self, step: int | None, call: Callable[[], Any]) -> Any:
        self._step = step
        self._since = time.perf_counter()
        if self._alarm is not None:  # the kernel interrupts the law when its budget is spent
            left_s = max(self.timeout_s - self.spent_s, 1e-6)
            signal.setitimer(signal.ITIMER_REAL, left_s, ALARM_REPEAT_S)
        try:
            return call()
        except _Overrun:
            raise self._timeout() from None
        finally:
            if self._alarm is not None:
                signal.setitimer(signal.ITIMER_REAL, 0)
            if self._since is not None:
                self.spent_s += time.perf_counter() - self._since
            self._since = None
            if self.spent_s > self.timeout_s:
                raise self._timeout() from None

    def _timeout(self) -> LawTimeout:
        where = "while it was being built" if self._step is None else f"at step {self._step}"
        return LawTimeout(
            f"{self.label} took more than its time budget of {self.timeout_s:g} s "
            f"(controller.law_timeout_s) {where}",
            self._step,
        )

    # -- the watchdog ---------------------------------------------------------------------------

    def _watch(self) -> None:
        poll_s = min(0.05, self.timeout_s / 4)
        while not self._stop.wait(poll_s):
            since = self._since
            if since is None:
                continue
            over_s = self.spent_s + (time.perf_counter() - since) - self.timeout_s
            if over_s <= 0:
                continue
            if self._fired is None:
                self._fired = time.perf_counter()
                self._interrupt()
            elif time.perf_counter() - self._fired > GRACE_S:
                self._give_up()
            else:
                self._interrupt()  # again: the law may have caught the first one

    def _interrupt(self) -> None:
        ctypes.pythonapi.PyThreadState_SetAsyncExc(
            ctypes.c_ulong(self._thread.ident), ctypes.py_object(_Overrun)
        )

    def _on_alarm(self, signum, frame) -> None:
        if self._since is None or self._stop.is_set():
            return
        now = time.perf_counter()
        if self._fired is None:
            self._fired = now
        elif now - self._fired > GRACE_S:
            self._give_up()
        raise _Overrun

    def _give_up(self) -> None:
        """The law would not give control back: end the process, saying why in one line."""
        message = str(self._timeout())
        with contextlib.suppress(Exception):
            os.write(2, f"wingman: error: {message}; it did not return when interrupted\n".encode())
        os._exit(STUCK_EXIT_CODE)
