"""The preview's predicted print: the simulator reads the same G-code convert writes."""

from __future__ import annotations

import base64
import io

import numpy as np
from PIL import Image

from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.image.io import LoadedImage
from octoprint_impression.core.palette import palette_colors
from octoprint_impression.core.pipeline import convert, preview
from octoprint_impression.core.preview_payload import preview_payload
from octoprint_impression.core.simulate.evaluate import evaluate


def _six_squares(settings) -> LoadedImage:
    rgb = np.zeros((40, 60, 3), np.uint8)
    for i, mix in enumerate(palette_colors(settings.palette)):
        r, c = divmod(i, 3)
        rgb[r * 20 : (r + 1) * 20, c * 20 : (c + 1) * 20] = [
            int(mix.rgb_hex[k : k + 2], 16) for k in (1, 3, 5)
        ]
    return LoadedImage.from_array(rgb)


def test_predicted_print_matches_a_simulation_of_the_written_file(tmp_path) -> None:
    settings = settings_from_dict({"placement": {"width_mm": 30}})
    img = _six_squares(settings)
    result = preview(img, settings, predict=True)
    ev = result.predicted
    assert ev is not None
    # Squares in the palette's own colours come out in those colours, nearly everywhere.
    assert ev.figures["top"]["coverage"] > 0.9
    assert ev.figures["top"]["delta_e"]["mean"] < 5
    # The simulation is of exactly the G-code convert writes.
    out = tmp_path / "six.gcode"
    convert(img, settings, out)
    again = evaluate(out.read_text(), settings, img, purge_mm3=())
    assert again.figures["top"] == ev.figures["top"]
    assert again.figures["wrong_color_mm2"] == ev.figures["wrong_color_mm2"]


def test_preview_without_predict_has_no_simulation() -> None:
    settings = settings_from_dict({"placement": {"width_mm": 30}})
    assert preview(_six_squares(settings), settings).predicted is None


def test_preview_payload_carries_the_predicted_pictures() -> None:
    settings = settings_from_dict({"placement": {"width_mm": 30}})
    payload = preview_payload(preview(_six_squares(settings), settings, predict=True))
    predicted = payload["predicted"]
    for key in ("top_png", "heatmap_png"):
        png = base64.b64decode(predicted[key].split(",", 1)[1])
        with Image.open(io.BytesIO(png)) as im:
            # 30 × 20 mm at the simulator's 8 px/mm, give or take a pixel of border.
            assert abs(im.width - 240) <= 4 and abs(im.height - 160) <= 4
            assert im.mode == "RGBA"
            assert np.asarray(im)[..., 3].mean() > 0.8 * 255
    assert 0 <= predicted["delta_e_mean"] < 5
    assert predicted["coverage"] > 0.9
