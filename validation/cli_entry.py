"""``python -m validation.cli_entry ...``: the ``wingman`` command without the console script."""

from validation.cli import console

if __name__ == "__main__":
    console()
