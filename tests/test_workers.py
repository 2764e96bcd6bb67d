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


def _flown(path: str) -> int:
    with open(path, "a") as f:
        f.write("flown\n")
    return sum(1 for _ in open(path))


def test_tasks_that_ask_the_same_run_fly_it_once(tmp_path):
    from wingman.validation.studies.validate import _same_run, run_tasks, work_counts

    log = str(tmp_path / "log")
    tasks = [(("run", "traditional"), _flown, (log,)), (("sweep", 0.0), _flown, (log,))]
    assert run_tasks(tasks, 2) == {("run", "traditional"): 1, ("sweep", 0.0): 1}
    assert open(log).read() == "flown\n"
    counts = work_counts(tasks, {"rows": [], "maps": []})
    assert (counts["tasks"], counts["tasks_distinct"]) == (2, 1)
    # the coupling sweep's a = 0 and a = 0.3 are the set's traditional and paper runs
    gain = "controller.coupling_gain"
    scenarios = ("paper", "traditional")
    assert _same_run("paper", {gain: 0.0}, scenarios) == ("traditional", {})
    assert _same_run("paper", {gain: 0.3}, scenarios) == ("paper", {})
    assert _same_run("paper", {gain: 0.1}, scenarios) == ("paper", {gain: 0.1})
    assert _same_run("paper", {gain: 0.0}, ("paper",)) == ("paper", {gain: 0.0})


def test_the_seeds_of_a_stochastic_claim_take_the_seed_its_run_flew():
    """The seed a scenario's run task flies (its page) is not flown again by its seeds task:
    the rows the audit reads are the same as with every seed flown."""
    from wingman.validation.studies.validate import (
        seed_rows,
        task_run,
        task_seeds,
        tasks_for,
        validation_set,
    )

    args = {k: a for k, fn, a in tasks_for(validation_set(False, [], [])) if fn is task_seeds}
    assert args[("seeds", "random-delay", "ideal")] == ("random-delay", "ideal", 10, 0)
    assert args[("seeds", "turbulence", "c172p")] == ("turbulence", "c172p", 10, 0)
    results = {
        ("seeds", "random-delay", "ideal"): task_seeds("random-delay", "ideal", 3, flown=0),
        ("run", "random-delay", "ideal"): task_run("random-delay", "ideal", {}),
    }
    assert results[("seeds", "random-delay", "ideal")]["seeds"] == [1, 2]
    assert (
        seed_rows(results, "random-delay", "ideal")
        == task_seeds("random-delay", "ideal", 3)["rows"]
    )
    del results[("run", "random-delay", "ideal")]  # a run task that failed: no rows, not 2 of 3
    assert seed_rows(results, "random-delay", "ideal") is None
