"""The other rendering intent's colour plan, for the preview's comparison.

The preview shows the chosen intent's whole job (plan, toolpath, G-code,
predicted print) and, beside it, only the colour plan the other intent would
make of the same picture: both plans share one :class:`~.colorplan.planner.PreparedPicture`
(one load, one resample, one SLIC pass), so the comparison costs a cluster,
cleanup and order stage, not a second job.

Each plan comes with the figures of ``benchmarks/bench_plan.py``'s intent
table: its mean ΔE00 against the picture (the plan's own stat) and the
Pearson correlation of the picture's and the plan's lightness, both blurred
by about 1 mm ("is the structure still there").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import sparse

from .colorplan.model import ColorPlan
from .colorplan.planner import PreparedPicture, make_color_plan
from .colorplan.reads import plan_key, prepare_key
from .config import INTENTS, Settings
from .progress import Progress

__all__ = [
    "LIGHTNESS_BLUR_MM",
    "IntentPlan",
    "MAX_KNOWN_PLANS",
    "KnownPlans",
    "lightness_correlation",
    "other_intent",
    "plan_other",
]

#: Blur of the lightness correlation, as in the benchmark's intent table.
LIGHTNESS_BLUR_MM = 1.0


@dataclass(frozen=True)
class IntentPlan:
    """A colour plan under one rendering intent with its comparison figures.

    Attributes
    ----------
    intent
        ``"perceptual"`` or ``"colorimetric"``.
    plan
        The colour plan.
    mean_delta_e00
        Mean ΔE00 of the plan against the picture (``plan.stats``).
    lightness_r
        Pearson r of picture and plan lightness blurred by
        :data:`LIGHTNESS_BLUR_MM`; NaN when either is flat.
    """

    intent: str
    plan: ColorPlan
    mean_delta_e00: float
    lightness_r: float


#: Plans a :class:`KnownPlans` holds at most (the newest; 1.6 MB each at the default size).
MAX_KNOWN_PLANS = 6


@dataclass(frozen=True, eq=False)
class KnownPlans:
    """A prepared picture and colour plans made from it, for the next preview of the file.

    ``prepared_for`` is :func:`~.colorplan.reads.prepare_key` of the settings the picture
    was prepared with; ``plans`` maps :func:`~.colorplan.reads.plan_key` of a plan's
    settings to the plan.  Plans are deterministic, so a kept plan is the plan
    :func:`~.colorplan.make_color_plan` would make again from the same picture.
    """

    prepared_for: str
    prepared: PreparedPicture
    plans: Mapping[str, ColorPlan] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # Kept for later previews and slices: an in-place write anywhere downstream would
        # change them all, so it fails where it happens instead.
        for array in self._arrays():
            array.setflags(write=False)

    def _arrays(self) -> list[np.ndarray]:
        return _arrays_of(self.prepared) + [a for p in self.plans.values() for a in _arrays_of(p)]

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays held (the picture's and the plans')."""
        return sum(a.nbytes for a in {id(a): a for a in self._arrays()}.values())

    def usable_for(self, settings: Settings) -> bool:
        """Whether a job with ``settings`` prepares the picture as this one was prepared."""
        return self.prepared_for == prepare_key(settings)

    def plan_for(self, settings: Settings) -> ColorPlan | None:
        """The kept plan a job with ``settings`` would make, or None."""
        return self.plans.get(plan_key(settings)) if self.usable_for(settings) else None

    def with_plans(self, settings: Settings, *plans: ColorPlan) -> KnownPlans:
        """These plans and ``plans`` (each made with ``settings`` but its own intent)."""
        kept = dict(self.plans)
        for plan in plans:
            key = plan_key(_with_intent(settings, str(plan.stats.get("intent"))))
            kept.pop(key, None)
            kept[key] = plan
        newest = dict(list(kept.items())[-MAX_KNOWN_PLANS:])
        return dataclasses.replace(self, plans=newest)


def _arrays_of(obj: Any, depth: int = 3) -> list[np.ndarray]:
    """The numpy arrays ``obj`` holds in its attributes (sparse matrices' parts too)."""
    if isinstance(obj, np.ndarray):
        return [obj]
    if sparse.issparse(obj):
        return [getattr(obj, name) for name in ("data", "indices", "indptr") if hasattr(obj, name)]
    if depth == 0 or not hasattr(obj, "__dict__"):
        return []
    return [a for value in vars(obj).values() for a in _arrays_of(value, depth - 1)]


def _with_intent(settings: Settings, intent: str) -> Settings:
    return dataclasses.replace(settings, image=dataclasses.replace(settings.image, intent=intent))


def other_intent(intent: str) -> str:
    """The rendering intent that is not ``intent``."""
    return next(i for i in INTENTS if i != intent)


def lightness_correlation(
    plan: ColorPlan, prepared: PreparedPicture, blur_mm: float = LIGHTNESS_BLUR_MM
) -> float:
    """Pearson r of the picture's and the plan's lightness, both blurred (masked).

    Parameters
    ----------
    plan
        A plan made from ``prepared`` (same grid).
    prepared
        The picture on the print grid.
    blur_mm
        Standard deviation of the Gaussian blur in millimetres.

    Returns
    -------
    float
        r in [-1, 1], or NaN when either blurred lightness map is constant.
    """
    from scipy.ndimage import gaussian_filter

    picture_l = prepared.image8.image_lab()[..., 0]
    mix_l = np.array([m.lab[0] for m in plan.mixes], dtype=np.float64)
    mask = (plan.cells >= 0) & (prepared.image8.index >= 0)
    if not mask.any():
        return math.nan
    plan_l = np.where(mask, mix_l[np.maximum(plan.cells, 0)], 0.0)
    sigma_px = blur_mm / plan.cell_pitch_mm
    weight = mask.astype(np.float64)
    # Normalised convolution: the blur does not pull edges toward the unpainted zeros.
    den = np.maximum(gaussian_filter(weight, sigma_px), 1e-9)
    a = (gaussian_filter(np.where(mask, picture_l, 0.0), sigma_px) / den)[mask]
    b = (gaussian_filter(plan_l, sigma_px) / den)[mask]
    if a.std() < 1e-9 or b.std() < 1e-9:
        return math.nan
    return float(np.corrcoef(a, b)[0, 1])


def intent_plan(plan: ColorPlan, prepared: PreparedPicture) -> IntentPlan:
    """A plan made from ``prepared`` with its comparison figures."""
    return IntentPlan(
        intent=str(plan.stats.get("intent")),
        plan=plan,
        mean_delta_e00=float(plan.stats["mean_delta_e00"]),
        lightness_r=lightness_correlation(plan, prepared),
    )


def plan_other(
    prepared: PreparedPicture,
    settings: Settings,
    progress: Progress = Progress(),
    known: KnownPlans | None = None,
) -> IntentPlan:
    """The colour plan of the intent ``settings`` do not choose, from the same picture.

    ``known``: plans already made from ``prepared``; the other intent's, when there, is
    taken as it is.

    Raises
    ------
    ConfigError, NothingToPrint, Cancelled
        As :func:`~.colorplan.make_color_plan`.
    """
    other = _with_intent(settings, other_intent(settings.image.intent))
    plan = known.plan_for(other) if known is not None else None
    if plan is None:
        plan = make_color_plan(prepared, other, progress)
    return intent_plan(plan, prepared)
