"""Can the loaded filaments make this picture?  Two figures of a colour plan.

The mixes a set of filaments can make span a limited gamut.  With cyan,
magenta and yellow, the lightest mix is yellow and the darkest a blend near
L* 40, so a landscape's white sky prints yellow and its shadows mid-grey;
the plan is the best those filaments can do, and nothing in its figures
says the user would do better with other spools.  :func:`filament_fit`
compares the plan with the picture it was made from, cell by cell:

* **lightness range**: the picture's L* from its 2nd to its 98th percentile,
  and the plan's (each cell the CIELAB the plan assumes its mix prints).
  The plan *compresses* the picture when its range is less than
  :attr:`FitThresholds.max_range_share` of a picture range of at least
  :attr:`FitThresholds.min_picture_range`;
* **neutrals**: the cells that are grey, white or black in the picture
  (chroma below :attr:`FitThresholds.neutral_chroma`).  When they are at
  least :attr:`FitThresholds.min_neutral_share` of the picture and their
  printed chroma averages above :attr:`FitThresholds.hue_chroma`, the plan
  *turns its neutrals into a hue*; the mix most of them get is named.

The preview carries the figures (:meth:`FilamentFit.as_dict`) and the
Impression tab words the warning, with the suggestion of spools one click
away.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .colorplan.model import ColorPlan

__all__ = ["FilamentFit", "FitThresholds", "filament_fit"]


@dataclass(frozen=True)
class FitThresholds:
    """When a plan's departure from its picture is worth a warning.

    Attributes
    ----------
    percentiles
        The ends of a lightness range (robust to a few specks).
    min_picture_range
        A picture whose lightness spans less than this (L*) is flat anyway.
    max_range_share
        The plan's lightness range below this share of the picture's warns.
    neutral_chroma
        C*ab below this is grey, white or black.
    min_neutral_share
        Neutrals covering less of the picture than this are not worth it.
    hue_chroma
        Neutrals printed at a mean C*ab above this are a hue, not a grey.
    """

    percentiles: tuple[float, float] = (2.0, 98.0)
    min_picture_range: float = 30.0
    max_range_share: float = 0.55
    neutral_chroma: float = 8.0
    min_neutral_share: float = 0.08
    hue_chroma: float = 20.0


@dataclass(frozen=True)
class FilamentFit:
    """How far a plan departs from its picture (see the module docstring).

    Attributes
    ----------
    lightness_picture, lightness_plan
        ``(low, high)`` L* of the picture and of the plan.
    range_share
        The plan's lightness range over the picture's.
    neutral_share
        Share of the painted cells that are neutral in the picture.
    neutral_chroma_plan
        Mean printed C*ab of those cells (0 without neutrals).
    neutral_mix
        The mix most neutral cells get, or ``None``.
    compressed, neutrals_tinted
        The two warnings.
    """

    lightness_picture: tuple[float, float]
    lightness_plan: tuple[float, float]
    range_share: float
    neutral_share: float
    neutral_chroma_plan: float
    neutral_mix: str | None
    compressed: bool
    neutrals_tinted: bool

    @property
    def warn(self) -> bool:
        """True when the filaments cannot make the picture (either warning)."""
        return self.compressed or self.neutrals_tinted

    def as_dict(self) -> dict[str, Any]:
        """JSON figures, rounded, with ``warn``."""
        out = asdict(self)
        out["lightness_picture"] = [round(v, 1) for v in self.lightness_picture]
        out["lightness_plan"] = [round(v, 1) for v in self.lightness_plan]
        out["range_share"] = round(self.range_share, 3)
        out["neutral_share"] = round(self.neutral_share, 3)
        out["neutral_chroma_plan"] = round(self.neutral_chroma_plan, 1)
        out["warn"] = self.warn
        return out


def filament_fit(
    plan: ColorPlan, picture_lab: np.ndarray, thresholds: FitThresholds = FitThresholds()
) -> FilamentFit | None:
    """Compare a colour plan's lightness and neutrals with its picture.

    Parameters
    ----------
    plan
        The colour plan; each cell prints its mix's ``lab``.
    picture_lab
        ``float`` array (rows, cols, 3): the picture's CIELAB on the plan's
        grid (the resampled image the plan was made from).
    thresholds
        When to warn.

    Returns
    -------
    FilamentFit or None
        ``None`` when the grids differ or the plan paints nothing.

    Examples
    --------
    A picture from black to white planned with two mixes at L* 40 and 85
    (cyan, magenta and yellow loaded) is compressed to 45 % of its range.
    """
    cells = np.asarray(plan.cells)
    lab = np.asarray(picture_lab, float)
    if lab.shape[:2] != cells.shape or not plan.mixes:
        return None
    painted = (cells >= 0) & np.isfinite(lab).all(axis=-1)
    if not painted.any():
        return None
    src = lab[painted]
    mix_lab = np.array([m.lab for m in plan.mixes], float).reshape(-1, 3)
    idx = cells[painted].astype(np.int64)
    out = mix_lab[idx]
    lo_p, hi_p = thresholds.percentiles
    pic = tuple(float(v) for v in np.percentile(src[:, 0], [lo_p, hi_p]))
    got = tuple(float(v) for v in np.percentile(out[:, 0], [lo_p, hi_p]))
    pic_range = pic[1] - pic[0]
    share = (got[1] - got[0]) / pic_range if pic_range > 1e-9 else 1.0
    compressed = pic_range >= thresholds.min_picture_range and share < thresholds.max_range_share

    neutral = np.hypot(src[:, 1], src[:, 2]) < thresholds.neutral_chroma
    n_share = float(neutral.mean())
    chroma = 0.0
    mix_name = None
    if neutral.any():
        chroma = float(np.hypot(out[neutral, 1], out[neutral, 2]).mean())
        most = int(np.bincount(idx[neutral], minlength=len(mix_lab)).argmax())
        mix_name = plan.mixes[most].name
    tinted = n_share >= thresholds.min_neutral_share and chroma > thresholds.hue_chroma
    return FilamentFit(
        lightness_picture=(pic[0], pic[1]),
        lightness_plan=(got[0], got[1]),
        range_share=float(share),
        neutral_share=n_share,
        neutral_chroma_plan=chroma,
        neutral_mix=mix_name,
        compressed=bool(compressed),
        neutrals_tinted=bool(tinted),
    )
