"""What Wingman writes: strict JSON, safe file names, output folders checked before any work.

Every JSON document Wingman prints or stores goes through :func:`dumps`: a non-finite number
becomes ``null`` (the run's status says why), so the output parses with any strict parser.
Names taken from scenarios and specs become file names only through :func:`safe_name`, so they
can never leave the output folder.
"""

from __future__ import annotations

import contextlib
import json
import math
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from wingman.validation.loop.scenario import ScenarioError

from wingman.folders import FolderError, FolderLock, OutputFolder

_UNSAFE = re.compile(r"[^A-Za-z0-9_.+-]")


def strict(obj: Any) -> Any:
    """``obj`` with numpy types as Python ones, tuples as lists and non-finite floats as None."""
    if isinstance(obj, dict):
        return {str(k): strict(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict(obj.tolist())
    if isinstance(obj, np.generic):
        return strict(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON text of ``obj`` (no NaN or Infinity tokens: they are ``null``)."""
    return json.dumps(strict(obj), allow_nan=False, **kwargs)


_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def printable(text: str, keep_newlines: bool = False) -> str:
    r"""``text`` for a terminal: control characters escaped as the JSON output escapes them.

    A name from a user's file (``\x1b[2J``, a newline) then shows as ``\u001b[2J``, ``\n``
    instead of acting on the terminal or splitting a one-line message.
    """

    def escape(m: re.Match) -> str:
        c = m.group()
        if keep_newlines and c == "\n":
            return c
        return json.dumps(c)[1:-1] if ord(c) < 0x20 else f"\\u{ord(c):04x}"

    return _CONTROL.sub(escape, text)


def safe_name(name: str) -> str:
    """A file name for ``name`` that stays in its folder (no separators, no leading dot)."""
    safe = _UNSAFE.sub("_", name).lstrip(".") or "_"
    return safe[:120]


def writable_dir(path: Path, option: str) -> Path:
    """Create ``path`` if needed and prove it writable now, before any run starts.

    Raises
    ------
    ScenarioError
        If ``path`` is an existing file or cannot be created or written (exit 2 at the door).
    """
    if path.exists() and not path.is_dir():
        raise ScenarioError(f"{option} {path}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ScenarioError(f"{option} {path}: cannot write there ({reason})") from None
    return path


@contextlib.contextmanager
def owned_output(
    path: Path, option: str, command: str, wait: bool = False
) -> Iterator[OutputFolder]:
    """An output folder for the length of a command: checked, locked, its own files only.

    The folder is created and proved writable (:func:`writable_dir`), locked against a second
    writer (:class:`wingman.folders.FolderLock`: refused naming the holder, or waited for with
    ``wait``), and cleared of Wingman's own temporaries left by a killed writer.

    Raises
    ------
    ScenarioError
        If the folder cannot be created or written, or another command is writing it.
    """
    writable_dir(path, option)
    try:
        with FolderLock(path, command, wait):
            folder = OutputFolder(path)
            folder.remove_stale_temporaries()
            yield folder
    except FolderError as exc:
        raise ScenarioError(f"{option} {exc.strerror}") from None


FORMATS = ("table", "json", "csv", "markdown", "latex")


def format_table(frame, fmt: str) -> str:
    """A pandas DataFrame as text through pandas' own writers.

    ``table`` (aligned text), ``json`` (records, strict: no NaN tokens), ``csv``, ``markdown``
    (GitHub pipes) or ``latex`` (a ``tabular`` to paste into a paper).
    """
    if fmt == "json":
        return dumps(frame.to_dict(orient="records"))
    if fmt == "csv":
        return frame.to_csv(index=False)
    if fmt == "markdown":
        return frame.to_markdown(index=False, floatfmt=".6g")
    if fmt == "latex":
        return frame.to_latex(index=False, float_format=lambda v: f"{v:.6g}", na_rep="--")
    return frame.to_string(index=False, float_format=lambda v: f"{v:.6g}")
