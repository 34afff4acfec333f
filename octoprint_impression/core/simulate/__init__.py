"""The predicted print and its figures: simulate produced G-code on a mixing hotend.

:func:`simulate` reads G-code text as a mixing firmware would, models the
mixing chamber as a first-in-first-out volume (what is deposited lags what
is commanded), and renders the first and the top layer; :mod:`.figures`
compares a render with the source image; :mod:`.purge` is the purge-tower
baseline; :func:`evaluate` does all of it for one job.
"""

from __future__ import annotations

from .chamber import Deposit, run_chamber
from .evaluate import Evaluation, evaluate, painting_rect
from .figures import PLA_DENSITY_G_MM3, compare_to_image, job_figures, nearest_mix_baseline
from .model import LayerRender, SimParams, Simulation
from .pictures import heatmap_rgba, png_bytes, render_rgba
from .purge import PurgeTowerEstimate, purge_tower
from .reader import Moves, read_gcode
from .render import Grid, rasterise
from .simulator import chamber_volume_mm3, simulate

__all__ = [
    "PLA_DENSITY_G_MM3",
    "Deposit",
    "Evaluation",
    "Grid",
    "LayerRender",
    "Moves",
    "PurgeTowerEstimate",
    "SimParams",
    "Simulation",
    "chamber_volume_mm3",
    "compare_to_image",
    "evaluate",
    "heatmap_rgba",
    "job_figures",
    "nearest_mix_baseline",
    "painting_rect",
    "png_bytes",
    "purge_tower",
    "rasterise",
    "read_gcode",
    "render_rgba",
    "run_chamber",
    "simulate",
]
