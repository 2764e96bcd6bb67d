"""``python -m wingman``: the ``wingman`` command line."""

from wingman.validation.cli import console

console()
