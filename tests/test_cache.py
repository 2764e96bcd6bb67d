"""The store of finished results that a second ``wingman validate`` reuses."""

from wingman.validation.studies import cache
from wingman.validation.studies.cache import ResultCache


def test_a_source_that_computes_results_changes_the_fingerprint_a_drawing_one_does_not(
    tmp_path, monkeypatch
):
    for package in ("controllers", "aircraft", "validation", "reports"):
        (tmp_path / package).mkdir()
        (tmp_path / package / "code.py").write_text("x = 1\n")
    monkeypatch.setattr(cache.resources, "files", lambda name: tmp_path / name.split(".")[-1])
    first = cache.fingerprint()
    (tmp_path / "reports" / "code.py").write_text("x = 2\n")  # a figure, a template
    assert cache.fingerprint() == first
    (tmp_path / "validation" / "code.py").write_text("x = 2\n")
    assert cache.fingerprint() != first


def test_a_stored_result_is_reused_and_fresh_or_broken_entries_are_computed(tmp_path):
    store = ResultCache(tmp_path / "runs")
    key = store.key("run_point", ("paper", {"delay.tau_s": 0.3}, "ideal", None))
    assert store.get(key) is None
    store.put(key, {"held": True})
    assert store.get(key) == {"held": True}
    assert ResultCache(tmp_path / "runs", fresh=True).get(key) is None
    (tmp_path / "runs" / f"{key}.pickle").write_bytes(b"\x80\x05trunc")  # a torn file
    assert store.get(key) is None
    assert store.counts() == {"reused": 1, "computed": 2}
    assert not list((tmp_path / "runs").glob(".wingman-cache-*"))  # no temporary left


def test_a_file_argument_keys_by_its_contents(tmp_path):
    scenario = tmp_path / "mine.toml"
    scenario.write_text("[delay]\ntau_s = 0.2\n")
    store = ResultCache(tmp_path / "runs")
    before = store.key("run", (str(scenario), "ideal"))
    scenario.write_text("[delay]\ntau_s = 0.3\n")
    assert store.key("run", (str(scenario), "ideal")) != before
