"""The local process pool: one BLAS thread per worker process, whatever the core count."""

from threadpoolctl import threadpool_info
from wingman.validation.studies.workers import process_pool


def _blas_threads() -> list[int]:
    import scipy.linalg  # noqa: F401  (SciPy's OpenBLAS, loaded after the worker started)

    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_pool_workers_run_one_blas_thread_each():
    with process_pool(2) as pool:
        counts = [pool.submit(_blas_threads).result() for _ in range(4)]
    # NumPy's and SciPy's OpenBLAS are both loaded by then.
    assert all(len(c) >= 2 and set(c) == {1} for c in counts), counts
