"""Imports every sub-command module so that each registers itself.

They are imported in the order ``--help`` lists them: the main jobs first.
"""

from __future__ import annotations

import importlib

for _name in ("plan", "convert", "simulate", "calibrate", "mix", "suggest"):
    importlib.import_module(f"{__package__}.{_name}")
