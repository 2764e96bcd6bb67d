"""Finished results kept by what produced them, so a second ``wingman validate`` reuses them.

A result is stored under the SHA-256 of its inputs: the function and its arguments, the
contents of any file an argument names, and a fingerprint of everything else a result depends
on (the source files of the packages that compute results, their scenarios and aircraft
files, and the installed versions of every runtime package; not ``reports``, which only draws
them, so a change to a figure or a template redraws the pages without flying again). Change
any of them and the result is computed again; ``--fresh`` ignores what is stored. Each entry
is one pickle written whole (a temporary file renamed), so an interrupted run leaves no half
entry.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import tempfile
from importlib import resources
from pathlib import Path
from typing import Any

from wingman.validation.provenance import runtime_packages

SOURCES = ("controllers", "aircraft", "validation")  # what a stored result is computed by
SUFFIXES = (".py", ".toml", ".xml", ".json", ".j2")


def fingerprint() -> str:
    """SHA-256 of the :data:`SOURCES` files and the installed runtime packages' versions."""
    h = hashlib.sha256()
    for package in SOURCES:
        root = Path(str(resources.files(f"wingman.{package}")))
        for path in sorted(p for p in root.rglob("*") if p.suffix in SUFFIXES):
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    h.update(repr(sorted(runtime_packages().items())).encode())
    return h.hexdigest()


def _file_contents(value: Any) -> bytes:
    """The bytes of a file an argument names (a user's scenario or aircraft path), else b""."""
    if isinstance(value, str) and (os.sep in value or value.endswith(".toml")):
        path = Path(value)
        if path.is_file():
            return path.read_bytes()
    return b""


class ResultCache:
    """Results stored under ``folder`` by the hash of their inputs (None: no cache).

    Parameters
    ----------
    folder : pathlib.Path or None
        Where entries live; created on first store.
    fresh : bool
        Compute everything again (entries are still written, for the next run).
    """

    def __init__(self, folder: Path | None, fresh: bool = False) -> None:
        self.folder, self.fresh = folder, fresh
        self._print = fingerprint() if folder is not None else ""
        self.hits = 0
        self.misses = 0

    def key(self, fn_name: str, args: tuple) -> str:
        """The entry name of ``fn_name(*args)``."""
        h = hashlib.sha256(self._print.encode())
        h.update(fn_name.encode())
        h.update(repr(args).encode())
        for a in args:
            h.update(_file_contents(a))
        return h.hexdigest()

    def get(self, key: str) -> Any | None:
        """A stored result, or None (counted as a hit or a miss)."""
        if self.folder is None or self.fresh:
            self.misses += 1
            return None
        path = self.folder / f"{key}.pickle"
        try:
            with open(path, "rb") as f:
                value = pickle.load(f)
        except (OSError, pickle.UnpicklingError, EOFError):
            self.misses += 1
            return None
        self.hits += 1
        return value

    def put(self, key: str, value: Any) -> None:
        """Store a result whole (a temporary of the cache's own, renamed)."""
        if self.folder is None:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.folder, prefix=".wingman-cache-", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                pickle.dump(value, f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, self.folder / f"{key}.pickle")
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def counts(self) -> dict[str, int]:
        """``{"reused": hits, "computed": misses}``."""
        return {"reused": self.hits, "computed": self.misses}
