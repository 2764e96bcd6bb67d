"""The local process pool every batch runs on: one worker per core, one BLAS thread per worker.

Parallelism comes from the processes. NumPy and SciPy each load their own OpenBLAS, which by
default keeps a thread per core that spins for a while after a threaded call; with one worker
process per core those threads compete with the workers themselves. Dask's nanny avoids this by
starting its workers with ``OPENBLAS_NUM_THREADS=1``, and :func:`process_pool` does the same for
the local pool. Measured with ``benchmarks/bench_montecarlo.py`` (smoke spec, 2 workers, 2
cores): 560-720 runs/min without the limit, 850-1090 with it.
"""

from __future__ import annotations

import os
import warnings
from concurrent.futures import ProcessPoolExecutor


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
