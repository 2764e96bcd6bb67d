"""Where every batch runs: the local process pool or a Dask cluster, behind one runner.

:class:`Runner` is the one way Monte Carlo, margins and validate hand out independent tasks
(``submit``, ``wait_any``, ``imap``), and it owns three promises:

* **interrupts are honoured**: the command line turns SIGINT and SIGTERM into
  :class:`Interrupted` (:func:`interrupts`); the runner then stops dispatching, keeps every
  finished result (in its store, when it has one), cancels what is queued and ends its worker
  processes at once, so the command exits within a second or two whatever the batch size;
* **finished work is kept**: with a store, each result is stored as soon as it is collected
  (the Monte Carlo parts, validate's result cache), finished tasks not yet collected included
  when an interrupt comes, and a task whose result is stored is not run again;
* **a lost worker costs little**: a crashed local worker breaks the pool; the runner builds a
  new one and runs the tasks it held once more, then reports them failed.

Parallelism comes from the processes. NumPy and SciPy each load their own OpenBLAS, which by
default keeps a thread per core that spins for a while after a threaded call; with one worker
process per core those threads compete with the workers themselves. Dask's nanny avoids this by
starting its workers with ``OPENBLAS_NUM_THREADS=1``, and :func:`process_pool` does the same for
the local pool. Measured with ``benchmarks/bench_montecarlo.py`` (smoke spec, 2 workers, 2
cores): 560-720 runs/min without the limit, 850-1090 with it.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import hashlib
import json
import os
import re
import signal
import sys
import threading
import warnings
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from wingman.validation.loop.scenario import ScenarioError

SCHEDULER_TIMEOUT_S = 10
ATTEMPTS = 2  # a task whose worker process is lost is run once more, then reported failed
POLL_S = 0.5  # the longest the main thread waits without looking at the world


class Interrupted(BaseException):
    """SIGINT or SIGTERM reached the command line (a BaseException, like KeyboardInterrupt).

    Attributes
    ----------
    signum : int
        The signal.
    kept : str or None
        What the interrupted work kept, said by the code that kept it (``12 of 24 runs
        stored in out/x``), for the one line the command line prints.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.kept: str | None = None

    @property
    def exit_code(self) -> int:
        """128 + the signal number: 130 for SIGINT, 143 for SIGTERM (the shells' convention)."""
        return 128 + self.signum


SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _on_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def interrupts() -> Iterator[None]:
    """While inside, SIGINT and SIGTERM raise :class:`Interrupted` in the main thread."""
    if not _on_main_thread():
        yield
        return

    def again(signum, frame):  # the work is already stopping: a second signal ends it now
        os.write(
            2,
            f"wingman: interrupted again ({signal.Signals(signum).name}): stopping now\n".encode(),
        )
        os._exit(128 + first[0])

    def handler(signum, frame):
        first.append(signum)
        for s in SIGNALS:
            signal.signal(s, again)
        raise Interrupted(signum)

    first: list[int] = []
    saved = {s: signal.signal(s, handler) for s in SIGNALS}
    try:
        yield
    finally:
        for s, h in saved.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


class deferred_interrupts:  # noqa: N801 - used as a context manager, like contextlib's
    """A section that a signal must not cut (writing a part, ending the workers).

    A signal that arrives inside is handled when the section ends (at once, unless an
    :class:`Interrupted` is already being handled: then it only confirms it).
    """

    def __enter__(self) -> deferred_interrupts:
        self._got: int | None = None
        self._saved: dict = {}
        if _on_main_thread():

            def record(signum, frame):
                self._got = signum

            self._saved = {s: signal.signal(s, record) for s in SIGNALS}
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        for s, h in self._saved.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        handling = isinstance(exc, Interrupted) or isinstance(sys.exc_info()[1], Interrupted)
        if self._got is not None and not handling:
            handler = self._saved.get(self._got)
            if callable(handler):
                handler(self._got, None)
        return False


def one_blas_thread() -> None:
    """Pool initializer: one thread for every BLAS of this worker process.

    The environment variable covers the libraries loaded later in the worker (SciPy's, on the
    first run that needs it); threadpoolctl covers those already loaded (NumPy's, inherited
    from the parent).
    """
    from threadpoolctl import threadpool_limits

    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    threadpool_limits(limits=1, user_api="blas")


def worker_init() -> None:
    """Pool initializer: one BLAS thread, no raw warnings, and signals left to the parent.

    A worker's warnings (numpy overflow in a diverging run, cvxpy accuracy notes) would print
    straight to the shared stderr; the runs report what matters in their own results. Ctrl-C in
    a terminal reaches every process of the group: the workers ignore it and the parent, which
    decides what is kept, ends them.
    """
    warnings.simplefilter("ignore")
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler: just end
    one_blas_thread()


def process_pool(workers: int | None) -> ProcessPoolExecutor:
    """A process pool of ``workers`` processes (one per core if None), one BLAS thread each."""
    return ProcessPoolExecutor(max_workers=workers, initializer=worker_init)


def end_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what is queued and end the worker processes now (what runs is abandoned).

    ``shutdown(cancel_futures=True)`` alone waits for the running tasks; Python 3.14 has
    ``terminate_workers()`` for this, and before it the pool's own process table is the only
    handle on its workers.
    """
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for p in processes:
        with contextlib.suppress(Exception):
            p.kill()
    for p in processes:
        with contextlib.suppress(Exception):
            p.join(timeout=2)
    # the pool's manager thread sees its workers gone and ends; shutting down while it still
    # runs races with it (Python < 3.14, gh-132969: a traceback of a closed pipe at exit)
    manager = getattr(pool, "_executor_manager_thread", None)
    if manager is not None:
        manager.join(timeout=2)
    pool.shutdown(wait=False, cancel_futures=True)


@contextlib.contextmanager
def owned_pool(workers: int | None) -> Iterator[ProcessPoolExecutor]:
    """:func:`process_pool`, ended at once (not waited for) when the block is interrupted."""
    pool = process_pool(workers)
    try:
        yield pool
    except BaseException:
        with deferred_interrupts():
            end_pool(pool)
        raise
    pool.shutdown(wait=True)


def parse_scheduler(address: str) -> str:
    """Check a ``dask.distributed`` scheduler address (``[tcp://]host:port``); returns it."""
    m = re.fullmatch(r"(?:(tcp|tls)://)?([A-Za-z0-9_.\-]+|\[[0-9A-Fa-f:]+\]):(\d{1,5})", address)
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        raise ScenarioError(
            f"--scheduler {address!r}: expected [tcp://]host:port, e.g. tcp://127.0.0.1:8786"
        )
    return f"{m.group(1) or 'tcp'}://{m.group(2)}:{m.group(3)}"


def connect(address: str):
    """A ``distributed.Client`` on ``address``; exit 2 if no scheduler answers in 10 s.

    Anything that answers but is not a Dask scheduler (a web server, random bytes: the
    handshake then fails in many ways, down to a ``MemoryError`` on a garbage length) is the
    same bad input, named.
    """
    from distributed import Client

    try:
        return Client(parse_scheduler(address), timeout=f"{SCHEDULER_TIMEOUT_S}s")
    except ScenarioError:
        raise
    except (OSError, TimeoutError) as exc:
        raise ScenarioError(
            f"--scheduler {address}: no scheduler answered within {SCHEDULER_TIMEOUT_S} s "
            f"({type(exc).__name__})"
        ) from None
    except Exception as exc:  # the handshake read something that is not Dask's protocol
        raise ScenarioError(
            f"--scheduler {address}: what answered is not a Dask scheduler ({type(exc).__name__})"
        ) from None


# ---- tasks, stores, the runner ----------------------------------------------------------------


class Task:
    """A submitted call and, once it is finished, its value or its error."""

    def __init__(self, fn: Callable, args: tuple, key: Any) -> None:
        self.fn, self.args, self.key = fn, args, key
        self.future: Any = None
        self.index: int | None = None
        self.attempts = 0
        self.stored = False  # whether the runner's store gives and keeps it
        self.finished = False
        self.value: Any = None
        self.error: BaseException | None = None

    def finish(self, value: Any = None, error: BaseException | None = None) -> None:
        """Record the outcome."""
        self.finished, self.value, self.error = True, value, error

    def result(self) -> Any:
        """The value; re-raises the task's error."""
        if self.error is not None:
            raise self.error
        return self.value


class Store(Protocol):
    """Where a runner keeps finished results (a batch's own files)."""

    def get(self, key: Any) -> tuple[bool, Any]:
        """``(True, value)`` for a stored key, else ``(False, None)``."""
        ...

    def put(self, task: Task) -> None:
        """Keep a finished task's outcome."""
        ...

    def flush(self) -> None:
        """Make everything put so far durable."""
        ...


def task_key(fn: Callable, args: tuple) -> str:
    """A stable identity of a call: its function, its arguments and the Wingman version."""
    from importlib.metadata import version

    from wingman.validation.output import strict

    text = json.dumps(
        strict([version("wingman"), fn.__module__, fn.__qualname__, list(args)]),
        sort_keys=True,
        default=repr,
    )
    return hashlib.sha256(text.encode()).hexdigest()


class _Serial:
    """Runs each task at once in this process (``workers=0``): for checks and tests."""

    def submit(self, fn: Callable, *args: Any) -> concurrent.futures.Future:
        fut: concurrent.futures.Future = concurrent.futures.Future()
        try:
            fut.set_result(fn(*args))
        except Exception as exc:
            fut.set_exception(exc)
        return fut


class Runner:
    """Independent tasks on the local pool, a Dask cluster or in this process, one interface.

    ``submit(fn, *args)`` returns a :class:`Task`; ``wait_any(tasks)`` the finished ones as
    soon as there is one; ``imap(fn, calls)`` runs many calls with a bounded number in flight
    and yields them as they finish. Built by :func:`runner`, which also ends it.
    """

    def __init__(
        self, kind: str, make: Callable[[], Any], capacity: int, store: Store | None
    ) -> None:
        self._kind, self._make, self.capacity, self.store = kind, make, capacity, store
        self._pool = make()
        self._open: set[Task] = set()

    def submit(self, fn: Callable, *args: Any, key: Any = None, stored: bool = True) -> Task:
        """Start ``fn(*args)`` on a worker (or take its stored result).

        ``stored=False``: a task the store neither gives nor keeps (its caller keeps it).
        """
        if key is None and self.store is not None and stored:
            key = task_key(fn, args)
        task = Task(fn, args, key)
        task.stored = stored and self.store is not None
        if task.stored:
            found, value = self.store.get(task.key)
            if found:
                task.finish(value)
                return task
        self._start(task)
        return task

    def _start(self, task: Task) -> None:
        task.attempts += 1
        self._open.add(task)
        if self._kind == "dask":
            task.future = self._pool.submit(task.fn, *task.args, pure=False, retries=1)
            return
        try:
            task.future = self._pool.submit(task.fn, *task.args)
        except BrokenProcessPool:  # a worker died since the last wait: the pool takes no work
            task.attempts -= 1  # not this task's doing: it never started
            task.future = None
            self._rebuild()  # starts every open task again, this one included

    def wait_any(self, tasks: Iterable[Task], timeout: float | None = POLL_S) -> list[Task]:
        """The tasks of ``tasks`` that are finished, waiting up to ``timeout`` for one.

        Finished results are stored (with a store) as they are collected here.
        """
        tasks = list(tasks)
        ready = [t for t in tasks if t.finished]
        if ready:
            return ready
        futures = {t.future: t for t in tasks if t.future is not None}
        if not futures:
            return []
        if self._kind == "dask":
            from distributed import wait

            try:
                done = wait(list(futures), timeout=timeout, return_when="FIRST_COMPLETED").done
            except TimeoutError:
                done = set()
        else:
            done = concurrent.futures.wait(futures, timeout, "FIRST_COMPLETED").done
        finished = []
        broken = False
        for fut in done:
            task = futures[fut]
            error = fut.exception()
            if isinstance(error, BrokenProcessPool) and task.attempts < ATTEMPTS:
                broken = True
                continue
            self._collect(task, None if error is not None else fut.result(), error)
            finished.append(task)
        if broken:
            self._rebuild()
        return finished

    def _collect(self, task: Task, value: Any, error: BaseException | None) -> None:
        task.finish(value, error)
        self._open.discard(task)
        if task.stored:
            self.store.put(task)

    def _rebuild(self) -> None:
        """A worker process died and took the pool with it: a new pool for the open tasks."""
        end_pool(self._pool)
        self._pool = self._make()
        for task in sorted(self._open, key=lambda t: t.attempts):
            fut = task.future
            if fut is not None and fut.done() and not fut.cancelled() and fut.exception() is None:
                self._collect(task, fut.result(), None)  # it finished before the pool broke
            elif task.attempts >= ATTEMPTS:
                self._collect(task, None, BrokenProcessPool("a worker process was lost twice"))
            else:
                self._start(task)

    def imap(self, fn: Callable, calls: Iterable[tuple], keys: Iterable[Any] | None = None):
        """Run ``fn(*args)`` for every ``args`` of ``calls``; yield each :class:`Task` as it ends.

        A task's ``index`` is its position in ``calls``; ``keys`` give the store's keys (the
        call's :func:`task_key` by default). At most a few tasks per worker are in flight:
        nothing waits in a queue that an interrupt would have to drain, and a batch of a
        million runs holds a few futures.
        """
        pending = enumerate(zip(calls, keys if keys is not None else _nones(), strict=False))
        inflight: set[Task] = set()
        window = max(2, 2 * self.capacity)
        while True:
            while len(inflight) < window:
                nxt = next(pending, None)
                if nxt is None:
                    break
                index, (args, key) = nxt
                task = self.submit(fn, *args, key=key)
                task.index = index
                inflight.add(task)
            if not inflight:
                return
            for task in self.wait_any(inflight):
                inflight.discard(task)
                yield task

    def close(self, interrupted: bool) -> None:
        """Store what has finished; on an interrupt, cancel the rest and end the workers now."""
        with deferred_interrupts():
            for task in list(self._open):
                fut = task.future
                if fut is not None and fut.done() and not fut.cancelled():
                    error = fut.exception()
                    if error is None:
                        self._collect(task, fut.result(), None)
            if self.store is not None:
                self.store.flush()
            if self._kind == "dask":
                if interrupted:
                    self._pool.cancel([t.future for t in self._open])
                self._pool.close()
            elif self._kind == "local":
                if interrupted:
                    end_pool(self._pool)
                else:
                    self._pool.shutdown(wait=True)


def _nones() -> Iterator[None]:
    while True:
        yield None


@contextlib.contextmanager
def runner(
    workers: int | None, scheduler: str | None = None, store: Store | None = None
) -> Iterator[Runner]:
    """A :class:`Runner` on ``workers`` local processes, or on the Dask ``scheduler``.

    ``workers=0`` runs every task in this process, one after the other. On an interrupt the
    runner keeps what is finished, ends its workers at once and says what it kept.
    """
    if workers == 0:
        r = Runner("serial", _Serial, 1, store)
    elif scheduler:
        client = connect(scheduler)
        threads = sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values())
        r = Runner("dask", lambda: client, max(1, threads), store)
    else:
        count = workers or os.cpu_count() or 1
        r = Runner("local", lambda: process_pool(count), count, store)
    try:
        yield r
    except Interrupted:
        r.close(interrupted=True)
        raise
    except BaseException:
        r.close(interrupted=True)
        raise
    r.close(interrupted=False)
