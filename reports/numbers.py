"""One number style for every table Wingman prints or writes: the report's and the CLI's.

Kept apart from :mod:`wingman.reports.build` so that the command line formats its tables
without importing the report's templates and figures.
"""

from __future__ import annotations

import math
from typing import Any


def number(value: Any, digits: int = 3) -> str:
    """``value`` in ``digits`` significant figures, plain decimals.

    A dash for a missing value; exponent notation only outside ``1e-4 <= |v| < 1e7``;
    values below 1e-12 in magnitude (round-off of a fit's bound) print as 0.
    """
    if value is None:
        return "-"
    if not isinstance(value, float):
        return str(value)
    if not math.isfinite(value):
        return "inf" if value > 0 else ("-inf" if value < 0 else "nan")
    if abs(value) < 1e-12:
        return "0"
    if not 1e-4 <= abs(value) < 1e7:
        return f"{value:.{digits}g}"
    rounded = float(f"{value:.{digits}g}")
    decimals = max(0, digits - 1 - math.floor(math.log10(abs(rounded))))
    text = f"{rounded:.{decimals}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text
