"""The sub-command modules; importing one registers it (:func:`load`).

They are listed in the order ``--help`` lists them: the main jobs first.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable

__all__ = ["NAMES", "load"]

#: Every sub-command; each is the module of the same name in this package.
NAMES = ("plan", "convert", "simulate", "calibrate", "mix", "suggest")


def load(names: Iterable[str] = NAMES) -> None:
    """Import (and so register) the sub-commands ``names``."""
    for name in names:
        importlib.import_module(f"{__package__}.{name}")
