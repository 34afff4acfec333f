"""The preview JSON: what the UI draws is the Toolpath the writer prints."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import ndimage

from harness.plans import CM_MEASURED, C, M, plan_from_cells
from octoprint_impression.core.colorplan.model import ColorPlan
from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.toolpath.planner import plan_toolpath
from octoprint_impression.core.toolpath_json import PREVIEW_VERSION, toolpath_to_preview


def _plan(shape=(120, 150), seed=5, k=3) -> ColorPlan:
    rng = np.random.default_rng(seed)
    fields = np.stack([ndimage.gaussian_filter(rng.normal(size=shape), 8) for _ in range(k)])
    cells = np.argmax(fields, axis=0).astype(np.int16)
    excluded = np.zeros(shape, bool)
    excluded[0, 0] = True
    return plan_from_cells(cells, (C, M, CM_MEASURED), order=(0, 2, 1), excluded=excluded)


@pytest.fixture(scope="module", params=["contour", "walk"])
def toolpath(request):
    return plan_toolpath(_plan(), settings_from_dict({"toolpath": {"strategy": request.param}}))


def _sections(preview: dict, layer: dict) -> list[dict]:
    if "same_as" not in layer:
        return layer["sections"]
    ref = next(lay for lay in preview["layers"] if lay["index"] == layer["same_as"])
    rotate = layer.get("section_rotate", [0] * len(layer["section_order"]))
    out = []
    for k, r in zip(layer["section_order"], rotate):
        sec = ref["sections"][k]
        out.append({"mix": sec["mix"], "paths": sec["paths"][r:] + sec["paths"][:r]})
    return out


def test_shape_and_json(toolpath):
    pv = toolpath_to_preview(toolpath)
    text = json.dumps(pv)
    assert json.loads(text) == pv
    assert pv["version"] == PREVIEW_VERSION == 1
    assert pv["width_mm"] == pytest.approx(30.0) and pv["height_mm"] == pytest.approx(24.0)
    assert pv["line_width_mm"] == 0.4
    assert pv["mixes"][0] == {
        "index": 0,
        "name": "C",
        "rgb": "#00a0e0",
        "ratios": [1.0, 0.0, 0.0],
        "measured": False,
        "blend": False,
    }
    assert pv["mixes"][2]["blend"] is True and pv["mixes"][2]["measured"] is True
    assert pv["mixes"][2]["ratios"] == [0.5, 0.5, 0.0]
    assert [lay["index"] for lay in pv["layers"]] == [0, 1, 2]
    assert [lay["z_mm"] for lay in pv["layers"]] == pytest.approx([0.3, 0.5, 0.7])
    assert len(pv["excluded"]) == 2 * len(toolpath.excluded_mm) >= 2
    assert pv["stats"]["paths"] == toolpath.stats["paths"]


def test_paths_and_travels_match_the_toolpath(toolpath):
    pv = toolpath_to_preview(toolpath)
    for layer, lay in zip(toolpath.layers, pv["layers"]):
        sections = _sections(pv, lay)
        assert [s["mix"] for s in sections] == [s.mix for s in layer.sections]
        flat_paths = [p for s in layer.sections for p in s.paths]
        drawn = [np.array(p).reshape(-1, 2) for s in sections for p in s["paths"]]
        assert len(drawn) == len(flat_paths)
        for d, p in zip(drawn, flat_paths):
            assert np.abs(d - p.points).max() <= 0.005 + 1e-9
        # Travels: end of each path to the start of the next, across sections.
        assert len(lay["travels"]) == len(flat_paths) - 1
        for t, a, b in zip(lay["travels"], flat_paths, flat_paths[1:]):
            assert np.allclose(t, [*a.points[-1], *b.points[0]], atol=0.006)
    # Identical layers are referenced, not repeated.  Odd layers have their
    # own paths (staggered seams, the walker's other subgrid), drawn in full.
    assert "sections" in pv["layers"][0]
    assert "sections" in pv["layers"][1]
    assert pv["layers"][2]["same_as"] == 0


def test_layer_selection(toolpath):
    assert [lay["index"] for lay in toolpath_to_preview(toolpath, layers="first")["layers"]] == [0]
    assert toolpath_to_preview(toolpath, layers="none")["layers"] == []
    # A layer given alone is in full, even if it repeats an unselected one.
    (only,) = toolpath_to_preview(toolpath, layers="1")["layers"]
    assert only["index"] == 1 and "sections" in only
    with pytest.raises(ValueError, match="layers"):
        toolpath_to_preview(toolpath, layers="odd")


def test_coordinates_rounded_to_hundredths(toolpath):
    pv = toolpath_to_preview(toolpath, layers="first")
    values = [v for s in pv["layers"][0]["sections"] for p in s["paths"] for v in p]
    assert all(round(v, 2) == v for v in values)


def test_large_painting_preview_stays_small():
    # 60 × 60 mm, three layers; scaled to a 200 × 200 mm painting it stays
    # under 3 MB (the preview grows with the area, layers are not repeated).
    plan = _plan((300, 300), seed=9, k=4)
    tp = plan_toolpath(plan, settings_from_dict({}))
    size = len(json.dumps(toolpath_to_preview(tp), separators=(",", ":")))
    assert size * (200 * 200) / (60 * 60) < 3_000_000
