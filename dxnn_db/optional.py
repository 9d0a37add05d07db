"""Importing an optional package (e.g. pycma for tuning = "cmaes") without its plotting.

pycma imports matplotlib.pyplot when it is imported (its interactive interface, cma.s, keeps a
handle on it), which costs 0.5-0.9 s a command and draws nothing here. While such a package is
imported for the first time, matplotlib is made unimportable; pycma then goes without the
handle (it warns, which is silenced) and imports matplotlib itself when asked to plot. A process
that has already imported matplotlib imports the package as usual.
"""

from __future__ import annotations

import importlib
import sys
import warnings
from types import ModuleType

_PLOTTING = ("matplotlib", "matplotlib.pyplot")


def import_without_plotting(name: str) -> ModuleType:
    """`importlib.import_module(name)`, with matplotlib out of reach during a first import."""
    if name in sys.modules or "matplotlib" in sys.modules:
        return importlib.import_module(name)
    blocked = [module for module in _PLOTTING if module not in sys.modules]
    for module in blocked:
        sys.modules[module] = None  # type: ignore[assignment] - an import of it raises ImportError
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*matplotlib")
            return importlib.import_module(name)
    finally:
        for module in blocked:
            if sys.modules.get(module, False) is None:
                del sys.modules[module]
