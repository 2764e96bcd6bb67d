"""Wingman: does a formation controller proven on an ideal model hold on fixed-wing aircraft.

The project's folders install under this one namespace: :mod:`wingman.controllers` (the paper,
Liu et al. 2026), :mod:`wingman.aircraft` (JSBSim and the point mass), :mod:`wingman.validation`
(one run, many runs, the CLI) and :mod:`wingman.reports` (HTML and exports).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("wingman")
except PackageNotFoundError:  # pragma: no cover - a source tree that was never installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
