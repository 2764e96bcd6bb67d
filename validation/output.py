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
import os
import re
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from wingman.reports.numbers import number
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
    if isinstance(obj, OutOfRange):  # beyond a searched range: no number (see the class)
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
    if path.is_symlink() and not path.exists():
        raise ScenarioError(
            f"{option} {path}: a symbolic link to {os.readlink(path)}, which does not exist"
        )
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


FORMATS = ("table", "csv", "markdown", "latex", "json")
DIGITS = 4  # significant figures of a number in a printed table (CSV and JSON keep them all)
LATEX_PACKAGES = ("booktabs",)


@dataclass(frozen=True)
class OutOfRange:
    """A value known only to lie beyond a searched range: ``> HI`` or ``< LO``.

    A margin whose search found no crossing is not missing: the tables print the bound
    (``> 30``); as a number it has none, so JSON gives ``null`` and CSV an empty cell (the
    range travels in its own columns).
    """

    side: str  # ">" or "<"
    limit: float

    def __str__(self) -> str:
        return f"{self.side} {number(float(self.limit), DIGITS)}"


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def cell(value: Any, digits: int = DIGITS) -> str:
    """One table cell as text: the report's number style, one missing-value convention.

    A missing value (None, NaN) is an empty cell; booleans are ``true``/``false`` as in JSON;
    lists are joined with commas; :class:`OutOfRange` is ``> HI`` / ``< LO``; text is
    :func:`printable`.
    """
    if isinstance(value, np.generic):
        value = value.item()
    if _missing(value):
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return number(value, digits)
    if isinstance(value, list | tuple | np.ndarray):
        return ", ".join(cell(v, digits) for v in value)
    if isinstance(value, dict):
        return ", ".join(f"{printable(str(k))}={cell(v, digits)}" for k, v in value.items())
    return printable(str(value))


def _numeric(values: list[Any]) -> bool:
    """Whether a column holds numbers only (it is then right-aligned)."""
    present = [v.item() if isinstance(v, np.generic) else v for v in values]
    present = [v for v in present if not _missing(v)]
    return bool(present) and all(
        isinstance(v, OutOfRange) or (isinstance(v, int | float) and not isinstance(v, bool))
        for v in present
    )


def _csv_value(value: Any) -> Any:
    if isinstance(value, OutOfRange):
        return None
    if isinstance(value, list | tuple | dict | np.ndarray):
        return dumps(value)
    return value


def format_table(frame: Any, fmt: str, digits: int = DIGITS) -> str:
    """A table (a pandas DataFrame, or a list of row dicts) as text in one of :data:`FORMATS`.

    Every format has the same columns, named as the frame's. ``json``: the rows as records,
    strict (a missing value is ``null``); ``csv``: every digit, a missing value empty;
    ``table`` (aligned text), ``markdown`` (GitHub pipes) and ``latex`` (a booktabs
    ``tabular``, text escaped, the packages it needs named in a comment line): numbers in
    ``digits`` significant figures (:func:`cell`), a missing value empty, a value beyond a
    searched range ``> HI`` / ``< LO``.
    """
    import pandas as pd
    from tabulate import tabulate

    if not isinstance(frame, pd.DataFrame):
        frame = pd.DataFrame(list(frame))
    columns = [str(c) for c in frame.columns]
    rows = frame.astype(object).to_numpy().tolist()
    if fmt == "json":
        return dumps([dict(zip(columns, r, strict=True)) for r in rows])
    if fmt == "csv":
        out = pd.DataFrame([[_csv_value(v) for v in r] for r in rows], columns=columns)
        return out.to_csv(index=False).rstrip("\n")
    if fmt not in FORMATS:
        raise ValueError(f"unknown table format {fmt!r} (one of {', '.join(FORMATS)})")
    align = ["right" if _numeric([r[i] for r in rows]) else "left" for i in range(len(columns))]
    text = [[cell(v, digits) for v in r] for r in rows]
    headers = [printable(c) for c in columns]
    if fmt == "markdown":
        text = [[c.replace("|", r"\|") for c in r] for r in text]
        headers = [c.replace("|", r"\|") for c in headers]
    tablefmt = {"table": "simple", "markdown": "github", "latex": "latex_booktabs"}[fmt]
    body = tabulate(
        text,
        headers=headers,
        tablefmt=tablefmt,
        disable_numparse=True,
        colalign=align or None,
    )
    if fmt == "latex":
        needs = ", ".join(LATEX_PACKAGES)
        return f"% wingman table: needs \\usepackage{{{needs}}} in the preamble\n{body}"
    return body


def flatten(record: dict[str, Any], prefix: str = "") -> tuple[dict[str, Any], dict[str, list]]:
    """A nested result as flat ``{dotted.key: value}`` scalars and ``{dotted.key: rows}`` tables.

    Tables nested in tables are flattened into dotted keys; a list of tables (rows of the same
    kind, such as the followers of a chain) becomes a table of its own, its rows flattened.
    """
    scalars: dict[str, Any] = {}
    tables: dict[str, list] = {}
    for key, value in record.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            inner, more = flatten(value, f"{name}.")
            scalars.update(inner)
            tables.update(more)
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            tables[name] = [flatten(v)[0] for v in value]
        else:
            scalars[name] = value
    return scalars, tables


def format_record(record: dict[str, Any], fmt: str, digits: int = DIGITS) -> str:
    """One result (``wingman ideal``, ``fly``, ``stability``) as text in one of :data:`FORMATS`.

    ``json``: the record itself; ``csv``: one ``key,value`` table, rows of nested tables
    under ``key.INDEX.column``; the other formats: a ``key``/``value`` table of the scalars,
    then each list of rows (the followers of a chain, the modes of Pi) as a table of its own
    under its key. Never a Python repr.
    """
    if fmt == "json":
        return dumps(record)
    scalars, tables = flatten(record)
    if fmt == "csv":
        for name, rows in tables.items():
            for i, row in enumerate(rows):
                scalars.update({f"{name}.{i}.{k}": v for k, v in row.items()})
        pairs = [{"key": k, "value": v} for k, v in scalars.items()]
        return format_table(pairs, "csv", digits)
    pairs = [{"key": k, "value": v} for k, v in scalars.items()]
    parts = [format_table(pairs, fmt, digits)]
    for name, rows in tables.items():
        title = {"table": f"{name}:", "markdown": f"**{name}**\n", "latex": f"% {name}"}[fmt]
        text = format_table(rows, fmt, digits)
        if fmt == "latex":  # one comment line naming the packages is enough
            text = text.split("\n", 1)[1]
        parts.append(f"{printable(title)}\n{text}")
    return "\n\n".join(parts)
