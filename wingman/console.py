"""The ``wingman`` console script: the command line, interruptible from its first instant.

Importing the command line (numpy, scipy, pandas) takes a second or two; a SIGINT or SIGTERM
in that time ends the command with one line and exit 130 or 143, as one later does, not with
a traceback of the import.
"""

from __future__ import annotations

import os
import signal
import sys


def _stop(code: int) -> None:
    print("wingman: interrupted while starting; nothing was run", file=sys.stderr)
    os._exit(code)


def console() -> None:
    """Run :func:`wingman.validation.cli.main` and exit with its code."""
    signal.signal(signal.SIGTERM, lambda signum, frame: _stop(128 + signum))
    try:
        from wingman.validation.cli import main
    except KeyboardInterrupt:
        _stop(130)
    code = main()
    for s in (signal.SIGINT, signal.SIGTERM):  # the work is over: a signal would only cut the exit
        signal.signal(s, signal.SIG_IGN)
    sys.exit(code)
