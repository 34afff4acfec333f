"""Plain JSON values from what the pipeline returns: the one sanitiser.

Results cross two boundaries as JSON: the worker's pipe to OctoPrint, and
OctoPrint's answers to the browser.  Python's ``json`` writes ``NaN`` and
``Infinity`` for non-finite floats, which is not JSON (a browser's
``JSON.parse`` refuses the whole answer), and it cannot write numpy values,
tuples of dataclasses or mappings with non-text keys at all.
:func:`json_safe` turns all of those into plain JSON types, with every
non-finite number as ``None`` (shown as "no figure" by the UI).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

__all__ = ["json_safe"]


def json_safe(value: Any) -> Any:
    """``value`` as plain JSON types; NaN and ±inf become ``None``.

    Handles dataclass instances (as a mapping of their fields), mappings (keys
    become text), lists and tuples, and numpy scalars and arrays (anything with
    ``tolist``).  Everything else is returned as it is.

    Examples
    --------
    >>> json_safe({"mean": float("nan"), "size": (3, 4), 1: float("inf")})
    {'mean': None, 'size': [3, 4], '1': None}
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: json_safe(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return json_safe(value.tolist())  # numpy scalar or array
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
