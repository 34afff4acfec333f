"""One print-time model: the writer's estimate (what OctoPrint shows) is the simulator's time.

Both call ``core.gcode.estimate.planned_times_s``: the writer on the moves its
formatter wrote, the simulator on the moves it reads back from the file.  The
jobs here are small versions of the benchmark jobs (photographs, the paper's
six squares, the walk strategy, hop and mirror).
"""

from __future__ import annotations

import numpy as np
import pytest
import skimage.data
from PIL import Image

from octoprint_impression.core.config import Settings, settings_from_dict
from octoprint_impression.core.gcode.estimate import planned_times_s
from octoprint_impression.core.palette import palette_colors
from octoprint_impression.core.pipeline import convert
from octoprint_impression.core.simulate import simulate


def _six_squares() -> np.ndarray:
    rgb = np.zeros((60, 90, 3), np.uint8)
    for i, mix in enumerate(palette_colors(Settings().palette)):
        r, c = divmod(i, 3)
        rgb[r * 30 : (r + 1) * 30, c * 30 : (c + 1) * 30] = [
            int(mix.rgb_hex[k : k + 2], 16) for k in (1, 3, 5)
        ]
    return rgb


JOBS = {
    "astronaut": (skimage.data.astronaut, {"placement": {"width_mm": 30}}),
    "coffee walk": (
        skimage.data.coffee,
        {"placement": {"width_mm": 30}, "toolpath": {"strategy": "walk"}},
    ),
    "six squares": (_six_squares, {"placement": {"width_mm": 30}}),
    "rocket, hop and mirror": (
        skimage.data.rocket,
        {"placement": {"width_mm": 30, "mirror": True}, "retraction": {"z_hop_mm": 0.4}},
    ),
}


@pytest.mark.parametrize("name", sorted(JOBS))
def test_writer_estimate_agrees_with_the_simulator_within_3_percent(name, tmp_path):
    image, data = JOBS[name]
    source = tmp_path / "in.png"
    Image.fromarray(image()).save(source)
    settings = settings_from_dict(data)
    gcode = tmp_path / "out.gcode"
    result = convert(str(source), settings, str(gcode))
    shown = result.analysis["estimatedPrintTime"]  # what OctoPrint shows
    simulated = simulate(gcode.read_text(encoding="utf-8"), settings).figures["time_s"]
    assert shown == pytest.approx(simulated, rel=0.03)
    # Not a trivially equal pair: the planner is slower than feed-rate time.
    no_accel = simulate(gcode.read_text(encoding="utf-8"), settings).figures["time_s_no_accel"]
    assert shown > no_accel


def _line(points: list[tuple[float, float]], feed_mm_s: float = 40.0):
    p = np.array([(x, y, 0.2) for x, y in points], float)
    n = len(p) - 1
    return p[:-1], p[1:], np.full(n, 0.03), np.full(n, feed_mm_s)


def test_splitting_a_line_into_collinear_moves_takes_no_longer():
    # The old writer model stopped to 8 mm/s between every two moves.
    whole = planned_times_s(*_line([(0, 0), (20, 0)]))[1].sum()
    pieces = planned_times_s(*_line([(0.2 * k, 0) for k in range(101)]))[1].sum()
    assert pieces == pytest.approx(whole, rel=1e-9)


def test_short_moves_before_a_reversal_brake_in_time():
    # 0.1 mm moves at 100 mm/s towards a reversal: braking from 100 mm/s takes
    # 5 mm, so the look-ahead must slow the moves before the last one (the old
    # simulator let them cruise and braked in the last 0.1 mm).
    pts = [(0.1 * k, 0) for k in range(101)] + [(0, 0)]
    t = planned_times_s(*_line(pts, feed_mm_s=100.0))[1]
    whole = planned_times_s(*_line([(0, 0), (10, 0), (0, 0)], feed_mm_s=100.0))[1]
    assert t.sum() == pytest.approx(whole.sum(), rel=1e-9)
    assert t[99] > 3 * (0.1 / 100.0)  # the move before the reversal is slow


def test_a_corner_is_taken_at_the_jerk_speed():
    # +X then +Y: each axis changes by the junction speed, so the jerk (8 mm/s)
    # is the corner speed.  Accelerating 8 -> 40 mm/s at 1000 mm/s² takes
    # 32 ms over 0.768 mm; a stop from 40 takes 40 ms over 0.8 mm.
    t = planned_times_s(*_line([(0, 0), (10, 0), (10, 10)]))[1]
    first = 2 * 0.032 + (10 - 2 * 0.768) / 40
    second = 0.032 + 0.040 + (10 - 0.768 - 0.8) / 40
    assert t[0] == pytest.approx(first, rel=1e-6)
    assert t[1] == pytest.approx(second, rel=1e-6)


def test_planning_in_windows_gives_the_times_of_planning_the_whole_file_at_once():
    # A random walk of short and long moves at print and travel speeds, with
    # retractions: windows of 50 moves (with their look-ahead) against one window.
    rng = np.random.default_rng(3)
    n = 3000
    steps = rng.choice([0.05, 0.2, 1.0, 8.0, 40.0], size=n) * rng.choice([-1, 1], size=(n, 1))
    axis = rng.integers(0, 2, size=n)
    delta = np.zeros((n, 3))
    delta[np.arange(n), axis] = steps[:, 0]
    retract = rng.random(n) < 0.05
    delta[retract] = 0.0
    end = np.cumsum(delta, axis=0)
    start = np.vstack([[0.0, 0.0, 0.2], end[:-1]])
    e = np.where(retract, -4.0, np.abs(steps[:, 0]) * 0.03)
    feed = rng.choice([20.0, 40.0, 150.0], size=n)
    whole = planned_times_s(start, end, e, feed, window_moves=10**9)[1]
    windows = planned_times_s(start, end, e, feed, window_moves=50)[1]
    assert np.allclose(windows, whole, rtol=1e-9, atol=1e-12)
