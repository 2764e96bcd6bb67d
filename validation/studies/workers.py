"""The local process pool every batch runs on: one worker per core, one BLAS thread per worker.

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
import os
import re
import warnings
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from wingman.validation.loop.scenario import ScenarioError

SCHEDULER_TIMEOUT_S = 10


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
    """Pool initializer: one BLAS thread, and no raw Python warnings on the user's terminal.

    A worker's warnings (numpy overflow in a diverging run, cvxpy accuracy notes) would print
    straight to the shared stderr; the runs report what matters in their own results.
    """
    warnings.simplefilter("ignore")
    one_blas_thread()


def process_pool(workers: int | None) -> ProcessPoolExecutor:
    """A process pool of ``workers`` processes (one per core if None), one BLAS thread each."""
    return ProcessPoolExecutor(max_workers=workers, initializer=worker_init)


def parse_scheduler(address: str) -> str:
    """Check a ``dask.distributed`` scheduler address (``[tcp://]host:port``); returns it."""
    m = re.fullmatch(r"(?:(tcp|tls)://)?([A-Za-z0-9_.\-]+|\[[0-9A-Fa-f:]+\]):(\d{1,5})", address)
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        raise ScenarioError(
            f"--scheduler {address!r}: expected [tcp://]host:port, e.g. tcp://127.0.0.1:8786"
        )
    return f"{m.group(1) or 'tcp'}://{m.group(2)}:{m.group(3)}"


def connect(address: str):
    """A ``distributed.Client`` on ``address``, or exit 2 if nothing answers in 10 s."""
    from distributed import Client

    try:
        return Client(parse_scheduler(address), timeout=f"{SCHEDULER_TIMEOUT_S}s")
    except (OSError, TimeoutError) as exc:
        raise ScenarioError(
            f"--scheduler {address}: no scheduler answered within {SCHEDULER_TIMEOUT_S} s "
            f"({type(exc).__name__})"
        ) from None


class Runner:
    """Independent tasks on the local pool or a Dask cluster, behind one interface.

    ``submit(fn, *args)`` returns a future; ``wait_any(futures)`` returns the finished ones as
    soon as at least one is. Monte Carlo, margins and validate run on it alike.
    """

    def __init__(self, pool: Any, dask: bool) -> None:
        self._pool, self._dask = pool, dask

    def submit(self, fn: Callable, *args: Any):
        """Start ``fn(*args)`` on a worker."""
        if self._dask:
            return self._pool.submit(fn, *args, pure=False)
        return self._pool.submit(fn, *args)

    def wait_any(self, futures) -> set:
        """The futures of ``futures`` that are done, waiting until one is."""
        if self._dask:
            from distributed import wait

            return set(wait(list(futures), return_when="FIRST_COMPLETED").done)
        return concurrent.futures.wait(futures, return_when="FIRST_COMPLETED").done


class _Serial:
    """Runs each task at once in this process (``workers=0``): for checks and tests."""

    def submit(self, fn: Callable, *args: Any) -> concurrent.futures.Future:
        fut: concurrent.futures.Future = concurrent.futures.Future()
        try:
            fut.set_result(fn(*args))
        except Exception as exc:
            fut.set_exception(exc)
        return fut


@contextlib.contextmanager
def runner(workers: int | None, scheduler: str | None = None) -> Iterator[Runner]:
    """A :class:`Runner` on ``workers`` local processes, or on the Dask ``scheduler``.

    ``workers=0`` runs every task in this process, one after the other.
    """
    if workers == 0:
        yield Runner(_Serial(), False)
        return
    if scheduler:
        with connect(scheduler) as client:
            yield Runner(client, True)
    else:
        with process_pool(workers) as pool:
            yield Runner(pool, False)
