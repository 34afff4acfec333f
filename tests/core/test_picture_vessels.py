"""A retina's vessels survive the plan: dark red ridges 0.8-1.5 mm wide on a red fundus.

The picture is made here: a fundus disc on black (as a fundus photograph is),
lighter at its centre, with grain, and a tree of branching vessels 0.8-1.5 mm
wide, darker than the fundus beside them by 8-12 L*.  The black surround makes
the perceptual intent compress the tones below the gamut, the fundus among
them; a vessel counts as kept where its planned lightness is darker than the
planned fundus around it by at least half of the picture's contrast there.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from skimage.morphology import skeletonize

from octoprint_impression.core import color
from octoprint_impression.core.colorplan.planner import make_color_plan
from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.image.io import LoadedImage

PX_PER_MM = 10
SIZE_MM = 60.0


def _vessel_tree(rng: np.random.Generator) -> list[tuple[np.ndarray, float]]:
    """Polylines (points in mm) with their widths: a trunk that branches twice, each
    branch thinner, bending as it goes."""
    out = []
    stack = [(np.array([14.0, 30.0]), 0.0, 1.5, 0)]
    while stack:
        start, heading, width, depth = stack.pop()
        pts = [start]
        for _ in range(30):
            heading += rng.normal(0, 0.06)
            pts.append(pts[-1] + 0.7 * np.array([np.cos(heading), np.sin(heading)]))
        pts_a = np.array(pts)
        out.append((pts_a, width))
        if depth < 3:
            for turn in (-0.55, 0.55):
                stack.append((pts_a[-1], heading + turn, max(width - 0.25, 0.8), depth + 1))
            # A side branch from the middle too.
            stack.append((pts_a[15], heading + 1.1, max(width - 0.35, 0.8), depth + 2))
    return out


def retina_picture() -> tuple[LoadedImage, np.ndarray]:
    """The synthetic fundus and its vessel mask (source pixels)."""
    n = int(SIZE_MM * PX_PER_MM)
    yy, xx = (np.mgrid[0:n, 0:n] + 0.5) / PX_PER_MM
    r = np.hypot(xx - SIZE_MM / 2, yy - SIZE_MM / 2)
    disc = r < SIZE_MM / 2 - 1
    fundus = np.array([0.85, 0.36, 0.20])
    vessel = np.array([0.70, 0.24, 0.15])
    shade = 1.0 - 0.35 * (r / (SIZE_MM / 2)) ** 2
    rgb = fundus[None, None] * shade[..., None]
    # Centre lines sampled every 0.05 mm, then every pixel's distance to the nearest.
    centre = np.zeros((n, n), bool)
    widths = np.zeros((n, n))
    for pts, width in _vessel_tree(np.random.default_rng(7)):
        for p, q in zip(pts[:-1], pts[1:]):
            t = np.linspace(0, 1, 15)[:, None]
            at = np.floor((p + t * (q - p)) * PX_PER_MM).astype(int)
            ok = ((at >= 0) & (at < n)).all(axis=1)
            centre[at[ok, 1], at[ok, 0]] = True
            widths[at[ok, 1], at[ok, 0]] = width
    dist, (ir, ic) = ndimage.distance_transform_edt(~centre, return_indices=True)
    dist = dist / PX_PER_MM
    width_at = widths[ir, ic]
    mask = (dist <= width_at / 2) & disc
    cover = np.clip(width_at / 2 - dist + 0.05, 0, 0.1) / 0.1
    ink = vessel[None, None] * shade[..., None]
    rgb = rgb * (1 - cover[..., None]) + ink * cover[..., None]
    rgb = rgb + np.random.default_rng(1).normal(0, 0.01, rgb.shape)
    rgb[~disc] = 0.02
    return LoadedImage.from_array(np.clip(rgb, 0, 1).astype(np.float32)), mask


def _ring_mean(values: np.ndarray, ok: np.ndarray, r_in: int, r_out: int) -> np.ndarray:
    """Mean of ``values`` over the cells of ``ok`` r_in..r_out cells away (square ring)."""

    def box_sum(v: np.ndarray, r: int) -> np.ndarray:
        return ndimage.uniform_filter(v, 2 * r + 1) * (2 * r + 1) ** 2

    v = np.where(ok, values, 0.0)
    num = box_sum(v, r_out) - box_sum(v, r_in)
    den = box_sum(ok.astype(float), r_out) - box_sum(ok.astype(float), r_in)
    return num / np.maximum(den, 1e-9)


def vessels_kept(image: LoadedImage, mask: np.ndarray, width_mm: float) -> float:
    """Share of the vessels' centre lines printed darker than the fundus around them by
    at least half of the picture's contrast there."""
    plan = make_color_plan(image, settings_from_dict({"placement": {"width_mm": width_mm}}))
    rows, cols = plan.cells.shape
    pick_r = ((np.arange(rows) + 0.5) * mask.shape[0] / rows).astype(int)
    pick_c = ((np.arange(cols) + 0.5) * mask.shape[1] / cols).astype(int)
    on = mask[pick_r][:, pick_c]
    src_l = color.srgb_to_lab(image.rgb[pick_r][:, pick_c].astype(np.float64))[..., 0]
    mix_l = np.array([m.lab[0] for m in plan.mixes])
    painted = plan.cells >= 0
    plan_l = np.where(painted, mix_l[np.maximum(plan.cells, 0)], 0.0)
    ground = painted & ~ndimage.binary_dilation(on, iterations=1) & (src_l > 20)
    cell = plan.cell_pitch_mm
    r_in, r_out = round(1.0 / cell), round(3.0 / cell)
    contrast = _ring_mean(src_l, ground, r_in, r_out) - src_l
    printed = _ring_mean(plan_l, ground, r_in, r_out) - plan_l
    centre = skeletonize(on) & painted
    return float((printed[centre] >= 0.5 * contrast[centre]).mean())


def test_the_synthetic_retina_has_the_contrast_it_claims():
    image, mask = retina_picture()
    lab = color.srgb_to_lab(image.rgb.astype(np.float64))
    near = ndimage.binary_dilation(mask, iterations=15) & ~ndimage.binary_dilation(
        mask, iterations=5
    )
    gap = np.median(lab[near][:, 0]) - np.median(lab[mask][:, 0])
    assert 8 <= gap <= 14, gap


def test_a_retinas_vessels_0_8_to_1_5_mm_wide_keep_their_contrast():
    image, mask = retina_picture()
    kept = vessels_kept(image, mask, SIZE_MM)
    assert kept >= 0.5, kept
