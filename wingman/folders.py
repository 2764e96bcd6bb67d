"""Output folders: Wingman owns only the files it writes there, and one writer at a time.

Every file Wingman writes into an output folder (``--out``, ``--save``) goes through
:class:`OutputFolder`, which imports nothing of the project (the reports use it as the studies
do):

* a file is written under a temporary name of Wingman's own (``.wingman-tmp.NAME.PID.XXXX``,
  created exclusively: never an existing file or a planted link) in the target's folder, then
  renamed over the target. The rename replaces a symbolic link at the target name instead of
  writing through it, and says so on stderr, so nothing outside the folder is ever written; a
  subfolder that is a link leaving the folder is replaced by a real folder the same way;
* the only files Wingman removes are its own temporaries left by a writer that was killed
  (:meth:`OutputFolder.remove_stale_temporaries`, under the lock): a user's ``*.tmp`` files, or
  anything else, are never touched;
* :class:`FolderLock` holds an exclusive ``flock`` on ``.wingman.lock`` for as long as a
  command writes the folder, with the holder's pid, host, command and start time in the file:
  a second writer is refused naming the holder, or waits for it (``--wait``). The lock is the
  kernel's, so it ends with its process however that process ends: no stale locks.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import re
import socket
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

TEMP_PREFIX = ".wingman-tmp."
_TEMP = re.compile(r"\.wingman-tmp\..+\.\d+\.[A-Za-z0-9_]+")
LOCK_NAME = ".wingman.lock"


class FolderError(OSError):
    """An output folder that cannot be owned: busy, not a folder, or not writable."""


def _note(text: str) -> None:
    print(f"wingman: note: {text}", file=sys.stderr)


class OutputFolder:
    """A folder Wingman writes into, without ever writing through a link that leaves it.

    Parameters
    ----------
    root : pathlib.Path
        The folder (created if needed). A root that is itself a link is the user's choice and
        is followed; links inside it are not.
    note : callable, optional
        Where the notes on replaced links go (stderr by default).
    """

    def __init__(self, root: Path, note: Callable[[str], None] = _note) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self._real = self.root.resolve()
        self._note = note

    def _inside(self, path: Path) -> bool:
        try:
            return path.resolve().is_relative_to(self._real)
        except (OSError, RuntimeError):  # a link loop: not inside anything
            return False

    def folder(self, relative: str | Path) -> Path:
        """The subfolder ``relative``, created, a real folder of this one (links replaced)."""
        path = self.root
        for part in Path(relative).parts:
            path = path / part
            if path.is_symlink():
                target = os.readlink(path)
                path.unlink()
                self._note(f"{path} was a link to {target}: replaced by a folder of its own")
            if path.exists() and not path.is_dir():
                raise FolderError(errno.ENOTDIR, f"{path}: exists and is not a folder")
            path.mkdir(exist_ok=True)
        return path

    def write_bytes(self, relative: str | Path, data: bytes) -> Path:
        """Write ``data`` to ``relative`` atomically (a temporary of its own, then a rename)."""
        relative = Path(relative)
        if relative.is_absolute() or ".." in relative.parts:
            raise FolderError(errno.EINVAL, f"{relative}: not a name inside {self.root}")
        parent = self.folder(relative.parent) if relative.parent != Path() else self.root
        target = parent / relative.name
        if target.is_symlink():
            outside = not self._inside(target)
            self._note(
                f"{target} was a link to {os.readlink(target)}"
                f"{' (outside ' + str(self.root) + ')' if outside else ''}: replaced by the file, "
                "the link's target is untouched"
            )
        fd, tmp = tempfile.mkstemp(
            prefix=f"{TEMP_PREFIX}{relative.name[:60]}.{os.getpid()}.", dir=parent
        )
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.chmod(tmp, 0o644)
            os.replace(tmp, target)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        return target

    def write_text(self, relative: str | Path, text: str) -> Path:
        """Write ``text`` (UTF-8) to ``relative`` atomically."""
        return self.write_bytes(relative, text.encode("utf-8"))

    def remove_stale_temporaries(self) -> list[Path]:
        """Remove Wingman's own temporaries (from a killed writer); nothing else. Hold the lock."""
        removed = []
        for path in self.root.rglob(f"{TEMP_PREFIX}*"):
            if _TEMP.fullmatch(path.name) and path.is_file() and not path.is_symlink():
                with contextlib.suppress(OSError):
                    path.unlink()
                    removed.append(path)
        return removed


class FolderLock:
    """One writer at a time in a folder: an exclusive ``flock`` on its ``.wingman.lock``.

    Parameters
    ----------
    root : pathlib.Path
        The folder.
    command : str
        What holds it (shown to a second writer).
    wait : bool
        Wait for the holder instead of refusing.
    """

    def __init__(self, root: Path, command: str, wait: bool = False) -> None:
        self.root, self.command, self.wait = Path(root), command, wait
        self._fd: int | None = None

    def _open(self) -> int:
        path = self.root / LOCK_NAME
        flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
        try:
            return os.open(path, flags, 0o644)
        except OSError as exc:
            if exc.errno != errno.ELOOP:  # ELOOP: a link planted at the lock's name
                raise
            path.unlink()
            _note(f"{path} was a link: replaced by Wingman's lock file")
            return os.open(path, flags, 0o644)

    def holder(self) -> str:
        """Who holds the lock, as its file says."""
        try:
            info = json.loads((self.root / LOCK_NAME).read_text() or "{}")
            return (
                f"{info.get('command', 'wingman')} (pid {info.get('pid')} on "
                f"{info.get('host')}, since {info.get('started')})"
            )
        except (OSError, ValueError, AttributeError):
            return "another wingman process"

    def __enter__(self) -> FolderLock:
        fd = self._open()
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if not self.wait:
                os.close(fd)
                raise FolderError(
                    errno.EBUSY,
                    f"{self.root} is being written by {self.holder()}: wait for it (--wait) "
                    "or give another folder",
                ) from None
            _note(f"{self.root} is being written by {self.holder()}: waiting (--wait)")
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)
            except BaseException:
                os.close(fd)
                raise
        info = {
            "command": self.command,
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": time.strftime("%Y-%m-%d %H:%M:%S"),
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        self._fd = fd
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor releases the flock
            self._fd = None
        return False
