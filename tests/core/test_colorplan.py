"""make_color_plan on synthetic images with known answers, and its guarantees."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image
from skimage import data
from skimage.measure import label
from skimage.transform import resize

from octoprint_impression.core import color
from octoprint_impression.core.colorplan.model import NO_PAINT
from octoprint_impression.core.colorplan.picture import plan_to_png
from octoprint_impression.core.colorplan.planner import make_color_plan
from octoprint_impression.core.config import Inlet, Mix, PaletteParams, settings_from_dict
from octoprint_impression.core.errors import Cancelled, ConfigError, NothingToPrint, PlacementError
from octoprint_impression.core.image.io import LoadedImage
from octoprint_impression.core.palette import gamut_mixes, palette_colors, predict_lab
from octoprint_impression.core.progress import Progress

SQ = 20  # pixels per square; one pixel per cell at width 60 px × 0.2 mm = 12 mm


def _settings(**groups):
    return settings_from_dict(groups)


def _six_squares() -> tuple[np.ndarray, list[str]]:
    mixes = palette_colors(PaletteParams())
    img = np.zeros((2 * SQ, 3 * SQ, 3), np.float32)
    names = []
    for i, m in enumerate(mixes):
        r, c = divmod(i, 3)
        img[r * SQ : (r + 1) * SQ, c * SQ : (c + 1) * SQ] = color.hex_to_rgb(m.rgb_hex)
        names.append(m.name)
    return img, names


@pytest.fixture(scope="module")
def photo() -> LoadedImage:
    small = resize(data.astronaut(), (120, 120), anti_aliasing=True)
    return LoadedImage.from_array(small.astype(np.float32))


def _regions(cells: np.ndarray) -> int:
    return int(label(cells.astype(int) + 1, background=0, connectivity=1).max())


def test_six_flat_squares_give_six_regions_of_the_exact_mixes():
    img, names = _six_squares()
    plan = make_color_plan(LoadedImage.from_array(img), _settings(placement={"width_mm": 12}))
    assert plan.grid == (2 * SQ, 3 * SQ)
    assert plan.width_mm == pytest.approx(12) and plan.height_mm == pytest.approx(8)
    assert sorted(m.name for m in plan.mixes) == sorted(names)
    assert _regions(plan.cells) == 6
    for i, name in enumerate(names):
        r, c = divmod(i, 3)
        block = plan.cells[r * SQ : (r + 1) * SQ, c * SQ : (c + 1) * SQ]
        assert {plan.mixes[v].name for v in np.unique(block)} == {name}
    assert plan.stats["mean_delta_e00"] < 0.5
    assert plan.stats["grid"] == [2 * SQ, 3 * SQ]
    assert sum(plan.stats["area_mm2"].values()) == pytest.approx(12 * 8)
    assert sorted(plan.order) == list(range(6))


def test_a_speck_under_a_line_square_is_merged_and_one_that_stands_out_stays_as_a_dot():
    mixes = {m.name: m for m in palette_colors(PaletteParams())}
    img = np.empty((40, 40, 3), np.float32)
    img[:] = color.hex_to_rgb(mixes["C"].rgb_hex)
    img[5:8, 5:6] = color.hex_to_rgb(mixes["M"].rgb_hex)  # 3 cells: under a line square
    image = LoadedImage.from_array(img)
    common = {"superpixel_size_px": 4, "k": 2}
    merged = make_color_plan(image, _settings(placement={"width_mm": 8}, image=common))
    assert [m.name for m in merged.mixes] == ["C"]
    assert (merged.cells == 0).all()
    # Specks of 9 cells, under the 1 mm² minimum (25 cells), on a ground without
    # texture: stars, each a dot of its own, as they stay without the cleanup.
    # Twelve of them: a mix must hold its switch-ahead (100 cells).
    dots = [(r, c) for r in (12, 19, 26, 33) for c in (12, 22, 32)]
    for r, c in dots:
        img[r : r + 3, c : c + 3] = color.hex_to_rgb(mixes["M"].rgb_hex)
    image = LoadedImage.from_array(img)
    for area in (1.0, 0.0):
        plan = make_color_plan(
            image, _settings(placement={"width_mm": 8}, image={**common, "min_area_mm2": area})
        )
        assert sorted(m.name for m in plan.mixes) == ["C", "M"], area
        m = [x.name for x in plan.mixes].index("M")
        for r, c in dots:
            assert (plan.cells[r : r + 3, c : c + 3] == m).all(), (area, r, c)


def test_fully_transparent_image_is_nothing_to_print(tmp_path):
    path = tmp_path / "clear.png"
    Image.new("RGBA", (30, 20), (255, 0, 0, 0)).save(path)
    with pytest.raises(NothingToPrint):
        make_color_plan(path, _settings(placement={"width_mm": 10}))


def test_alpha_holes_are_no_paint(tmp_path):
    rgba = np.zeros((40, 40, 4), np.uint8)
    rgba[..., :3] = (0, 160, 224)
    rgba[..., 3] = 255
    rgba[10:30, 10:30, 3] = 0
    path = tmp_path / "hole.png"
    Image.fromarray(rgba, "RGBA").save(path)
    plan = make_color_plan(path, _settings(placement={"width_mm": 8}))
    assert (plan.cells[10:30, 10:30] == NO_PAINT).all()
    painted = plan.cells != NO_PAINT
    assert painted.sum() == 40 * 40 - 20 * 20
    assert [m.name for m in plan.mixes] == ["C"]
    assert plan.stats["area_mm2"]["C"] == pytest.approx((1600 - 400) * 0.04)
    png = Image.open(__import__("io").BytesIO(plan_to_png(plan)))
    # What a browser shows: the decoded pixels (a palette PNG with a transparent index).
    arr = np.asarray(png.convert("RGBA"))
    assert arr.shape == (40, 40, 4)
    assert (arr[10:30, 10:30, 3] == 0).all() and (arr[0, 0] == (0, 160, 224, 255)).all()


@pytest.mark.parametrize("mode", ["nearest", "auto"])
def test_same_input_gives_a_byte_identical_plan(photo, mode):
    settings = _settings(placement={"width_mm": 20}, image={"palette_mode": mode})
    a = make_color_plan(photo, settings)
    b = make_color_plan(photo, settings)
    assert a.cells.tobytes() == b.cells.tobytes()
    assert a.excluded.tobytes() == b.excluded.tobytes()
    assert a.mixes == b.mixes and a.order == b.order
    sa, sb = dict(a.stats), dict(b.stats)
    sa.pop("times_s"), sb.pop("times_s")
    assert sa == sb
    assert plan_to_png(a) == plan_to_png(b)
    json.dumps(a.stats)  # serialisable


def test_plan_is_printable_and_consistent(photo):
    plan = make_color_plan(photo, _settings(placement={"width_mm": 20}))
    st = plan.stats
    assert plan.cells.dtype == np.int16 and plan.grid == (100, 100)
    used = np.unique(plan.cells[plan.cells >= 0])
    assert used.tolist() == list(range(len(plan.mixes)))  # only used mixes, re-indexed
    lab = label(plan.cells.astype(int) + 1, background=0, connectivity=1)
    assert np.bincount(lab.ravel())[1:].min() >= st["min_area_cells"]
    # SLIC aims at painted / superpixel_size_px; enforcing connectivity merges some.
    assert 0.5 * 100 * 100 / 23 < st["superpixels"] <= 1.1 * 100 * 100 / 23
    assert set(st["times_s"]) >= {"superpixels", "cluster", "cleanup", "order"}
    assert st["clusters"] == 6


def test_auto_beats_the_fixed_six_on_a_photo(photo):
    fixed = make_color_plan(
        photo, _settings(placement={"width_mm": 20}, image={"palette_mode": "nearest"})
    )
    auto = make_color_plan(
        photo, _settings(placement={"width_mm": 20}, image={"palette_mode": "auto"})
    )
    assert auto.stats["mean_delta_e00"] < 0.9 * fixed.stats["mean_delta_e00"]
    assert len(auto.mixes) <= 6 and auto.stats["auto_candidates"] == 66
    assert auto.stats["mixes"] == [m.name for m in auto.mixes]


def test_auto_finds_the_gamut_mixes_an_image_is_made_of():
    palette = PaletteParams()
    wanted = [
        m for m in gamut_mixes(palette, 0.1) if m.name in ("C30+Y70", "C70+M30", "M60+Y40", "C")
    ]
    assert len(wanted) == 4
    img = np.zeros((20, 80, 3), np.float32)
    for i, m in enumerate(wanted):
        img[:, i * 20 : (i + 1) * 20] = color.lab_to_srgb(np.array(predict_lab(palette, m.ratios)))
    plan = make_color_plan(
        LoadedImage.from_array(img),
        _settings(placement={"width_mm": 16}, image={"palette_mode": "auto", "k": 4}),
    )
    assert sorted(m.name for m in plan.mixes) == sorted(m.name for m in wanted)
    assert plan.stats["mean_delta_e00"] < 1.0


def test_distinct_gives_every_cluster_its_own_mix():
    blues = np.zeros((20, 60, 3), np.float32)
    for i, rgb in enumerate(((0.0, 0.55, 0.85), (0.05, 0.65, 0.95), (0.1, 0.5, 0.75))):
        blues[:, i * 20 : (i + 1) * 20] = rgb
    image = LoadedImage.from_array(blues)
    near = make_color_plan(
        image,
        _settings(
            placement={"width_mm": 12},
            image={"k": 3, "palette_mode": "nearest", "intent": "colorimetric"},
        ),
    )
    dist = make_color_plan(
        image, _settings(placement={"width_mm": 12}, image={"k": 3, "palette_mode": "distinct"})
    )
    assert [m.name for m in near.mixes] == ["C"]
    assert len(dist.mixes) == 3
    with pytest.raises(ConfigError, match="distinct"):
        make_color_plan(
            image,
            _settings(
                placement={"width_mm": 12},
                image={"k": 3, "palette_mode": "distinct"},
                palette={
                    "mixes": [
                        {"name": "C", "ratios": [1, 0, 0]},
                        {"name": "M", "ratios": [0, 1, 0]},
                    ]
                },
            ),
        )


def test_two_and_five_inlet_palettes(photo):
    two = PaletteParams(
        inlets=(Inlet("Cyan", "#00a0e0"), Inlet("Yellow", "#ffe000")),
        mixes=(Mix("C", (1, 0)), Mix("Y", (0, 1)), Mix("CY", (1, 1))),
    )
    five = PaletteParams(
        inlets=(
            Inlet("Cyan", "#00a0e0"),
            Inlet("Magenta", "#e0007a"),
            Inlet("Yellow", "#ffe000"),
            Inlet("Black", "#202020"),
            Inlet("White", "#f4f4f4"),
        ),
        mixes=(Mix("K", (0, 0, 0, 1, 0)), Mix("W", (0, 0, 0, 0, 1))),
    )
    from octoprint_impression.core.config import settings_to_dict

    for palette, mode in ((two, "nearest"), (five, "auto")):
        data_ = settings_to_dict(_settings(placement={"width_mm": 16}))
        data_["palette"] = settings_to_dict(_settings())["palette"] | {
            "inlets": [{"name": i.name, "color": i.color} for i in palette.inlets],
            "mixes": [{"name": m.name, "ratios": list(m.ratios)} for m in palette.mixes],
        }
        data_["image"].update(palette_mode=mode, auto_step=0.25)
        plan = make_color_plan(photo, settings_from_dict(data_))
        n = len(palette.inlets)
        assert all(len(m.ratios) == n and sum(m.ratios) > 0 for m in plan.mixes)
        assert 1 <= len(plan.mixes) <= 6
    assert plan.stats["auto_candidates"] == 70  # 4 parts over 5 inlets


def test_progress_rises_to_one_and_cancel_stops(photo):
    seen: list[float] = []
    make_color_plan(photo, _settings(placement={"width_mm": 20}), Progress(seen.append))
    assert seen == sorted(seen) and seen[-1] == pytest.approx(1.0) and len(seen) >= 8
    calls = [0]

    def cancelled() -> bool:
        calls[0] += 1
        return calls[0] > 3

    with pytest.raises(Cancelled):
        make_color_plan(
            photo, _settings(placement={"width_mm": 20}), Progress(is_cancelled=cancelled)
        )


def test_grid_follows_size_line_width_and_bed(photo):
    p = make_color_plan(photo, _settings(placement={"height_mm": 10}, print={"line_width_mm": 0.5}))
    assert p.cell_pitch_mm == 0.25 and p.grid == (40, 40)
    small_bed = {"machine": {"bed_width_mm": 60, "bed_depth_mm": 40}}
    fit = make_color_plan(
        photo, _settings(**small_bed, placement={"fit_margin_mm": 5}, print={"prime_line": False})
    )
    assert fit.height_mm <= 30 + 1e-9 and fit.height_mm > 29.5 and fit.grid[0] == 150
    # With the prime line, its 6 mm strip along the front edge is kept clear as well.
    fit = make_color_plan(photo, _settings(**small_bed, placement={"fit_margin_mm": 5}))
    assert fit.height_mm <= 28 + 1e-9 and fit.height_mm > 27.5
    with pytest.raises(PlacementError, match="does not fit"):
        make_color_plan(photo, _settings(placement={"width_mm": 300}))
    with pytest.raises(PlacementError, match="smaller than two lines"):
        make_color_plan(photo, _settings(placement={"width_mm": 1}, print={"line_width_mm": 2}))


@pytest.mark.parametrize("mode", ["nearest", "auto"])
def test_a_measured_colour_is_what_the_plan_matches(mode):
    grey = np.full((30, 30, 3), 0.5, np.float32)
    mixes = [
        {"name": "C", "ratios": [1, 0, 0]},
        {"name": "M", "ratios": [0, 1, 0]},
        {"name": "Y", "ratios": [0, 0, 1]},
        # Off the 10 % grid, and measured: a blend the model would call near-black.
        {"name": "grey blend", "ratios": [0.33, 0.33, 0.34], "measured_color": "#808080"},
    ]
    settings = _settings(
        placement={"width_mm": 6}, palette={"mixes": mixes}, image={"palette_mode": mode, "k": 2}
    )
    plan = make_color_plan(LoadedImage.from_array(grey), settings)
    assert [m.name for m in plan.mixes] == ["grey blend"]
    assert plan.mixes[0].measured and plan.mixes[0].rgb_hex == "#808080"
    assert plan.stats["mean_delta_e00"] < 0.5


def test_every_palette_mode_and_intent_a_setting_offers_has_its_entry():
    # The settings' choices and the planner's tables are one list: a mode the UI
    # offers plans, and a name outside the table is refused with the setting's key.
    from octoprint_impression.core.colorplan import modes
    from octoprint_impression.core.config import INTENTS, PALETTE_MODES

    assert set(modes.PALETTE_MODE_METHODS) == set(PALETTE_MODES)
    assert set(modes.INTENT_METHODS) == set(INTENTS)
    with pytest.raises(ConfigError, match="image.palette_mode"):
        modes.palette_mode("closest")
    with pytest.raises(ConfigError, match="image.intent"):
        modes.rendering_intent("vivid")
