"""``python -m wingman``: the ``wingman`` command line."""

from wingman.console import console

console()
