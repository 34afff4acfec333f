"""What of the settings a prepared picture and a colour plan read: the keys they are kept by.

A preview keeps the picture it prepared (resampled and segmented) and the plans it made
(:class:`~..intent_compare.KnownPlans`); the next preview of the same file starts from
them when its settings differ only where they do not reach.  The tab's number of
colours and palette mode change the plan but not the prepared picture, its rendering
intent and toolpath strategy change neither the picture nor the other intent's plan.

The lists below are what the code reads, and ``tests/core/test_intent_compare.py``
prepares and plans with everything else unreadable: a stage that came to read more
fails that test rather than reuse a picture or a plan it should not.
"""

from __future__ import annotations

import json
from typing import Any

from ..config import Settings, settings_to_dict

__all__ = ["PLAN_FREE_GROUPS", "PREPARE_READS", "plan_key", "prepare_key"]

#: What :func:`~.planner.prepare_picture` reads, by settings group (None: the whole group):
#: the grid (placement, the bed, the line width; the prime line's strip, which a painting
#: fitted to the bed keeps clear) and the superpixels.
PREPARE_READS: dict[str, tuple[str, ...] | None] = {
    "image": ("max_pixels", "superpixel_size_px", "compactness", "edge_contrast"),
    "print": ("line_width_mm", "prime_line"),
    "placement": None,
    "machine": None,
}

#: Settings groups no colour plan reads.
PLAN_FREE_GROUPS = ("toolpath", "retraction", "spools")


def _key(tree: dict[str, Any]) -> str:
    return json.dumps(tree, sort_keys=True, separators=(",", ":"), default=str)


def prepare_key(settings: Settings) -> str:
    """The settings a prepared picture depends on, as one string."""
    tree = settings_to_dict(settings)
    part = {
        group: tree[group] if names is None else {name: tree[group][name] for name in names}
        for group, names in PREPARE_READS.items()
    }
    return _key(part)


def plan_key(settings: Settings) -> str:
    """The settings a colour plan depends on (its prepared picture's among them), as one string."""
    tree = settings_to_dict(settings)
    return _key({group: value for group, value in tree.items() if group not in PLAN_FREE_GROUPS})
