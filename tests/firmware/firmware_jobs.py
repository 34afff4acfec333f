"""Small real jobs for the firmware tests: the paper's six squares and a photograph.

Both are written by the plugin's own pipeline (:func:`convert`) into tiny one-layer paintings
so that real Marlin prints each in seconds at MARLIN_SIM_SPEED 3.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from harness.marlin import E_STEPS_PER_MM, NOZZLE_TEMP_C, SMALL_BED
from octoprint_impression.core.config import Settings, settings_from_dict
from octoprint_impression.core.gcode.estimate import GcodeStats
from octoprint_impression.core.palette import palette_colors
from octoprint_impression.core.pipeline import convert

#: A tiny painting: one layer, no prime line (it is one mix, printed slowly), a hot end
#: above Marlin's EXTRUDE_MINTEMP (170 °C) but no bed heating; the tests keep the nozzle at
#: that temperature between jobs, so a job's ``M109`` waits only Marlin's residency time.
SMALL = {
    "print": {"layers": 1, "nozzle_temp_c": NOZZLE_TEMP_C, "bed_temp_c": 0, "prime_line": False},
    "machine": dict(SMALL_BED),
}
WIDTH_MM = {"squares": 12.0, "photo": 10.0}

_E_WORD = re.compile(r"\bE(-?\d+(?:\.\d+)?)")
#: The lines that choose a mix, in every Marlin dialect.
MIX_LINE = re.compile(r"^(T\d+|M163 S\d+ P[\d.]+|M164 S\d+)$")


def net_e_mm(lines: list[str]) -> float:
    """The sum of every E word of the moves: the filament a job leaves fed (M83, relative E)."""
    total = 0.0
    for raw in lines:
        code = raw.split(";", 1)[0].strip()
        if code.startswith(("G0 ", "G1 ")):
            m = _E_WORD.search(code)
            if m:
                total += float(m.group(1))
    return total


def ratios_of_last_extrusion(lines: list[str], n_inlets: int = 3) -> list[float]:
    """The mix (summing to 1) Marlin extrudes the job's last E move in.

    Read the way Marlin's mixer keeps its state: ``M163 S<i> P<r>`` collects, ``M164 S<t>``
    stores into tool t, ``T<t>`` selects; every tool starts as Marlin boots
    (``Mixer::reset_vtools``: tool t pure filament t + 1, beyond the inlets filament 1).
    The job's end puts the tools back after its last move, so the retraction still pending
    then was pulled in this mix.
    """
    tools = {
        t: [1.0 if i == (t if t < n_inlets else 0) else 0.0 for i in range(n_inlets)]
        for t in range(16)
    }
    collector = [0.0] * n_inlets
    active, last = 0, None
    for raw in lines:
        words = raw.split(";", 1)[0].split()
        if not words:
            continue
        head, args = words[0], {w[0]: w[1:] for w in words[1:] if w}
        if head == "M163":
            collector[int(args["S"])] = float(args["P"])
        elif head == "M164":
            total = sum(collector)
            tools[int(args.get("S", active))] = [c / total for c in collector]
        elif re.fullmatch(r"T\d+", head):
            active = int(head[1:])
        elif head in ("G0", "G1") and "E" in args:
            last = list(tools[active])
    assert last is not None, "the job extrudes nothing"
    return last


def assert_inlet_1_only(moved_mm: list[float]) -> None:
    """An ordinary ``T0`` + ``G1 E10`` moved filament 1 by 10 mm and no other filament.

    The other steppers must not have made a single step.  Filament 1 may be one step
    (0.002 mm) short: once in twelve jobs, on a machine under load 16, the simulator made
    4999 of the 5000 steps (9.998 mm); a mix left behind would move the others by millimetres.
    """
    assert len(moved_mm) == 3, moved_mm
    assert moved_mm[1:] == [0.0, 0.0], f"T0 still moves other filaments: {moved_mm}"
    assert abs(moved_mm[0] - 10.0) <= 1 / E_STEPS_PER_MM + 1e-9, moved_mm


def six_squares(path: Path) -> Path:
    """The paper's test image: six squares in the default palette's first six mixes."""
    colours = [m.rgb_hex for m in palette_colors(Settings().palette)][:6]
    rgb = np.zeros((40, 60, 3), np.uint8)
    for i, hx in enumerate(colours):
        r, c = divmod(i, 3)
        rgb[r * 20 : (r + 1) * 20, c * 20 : (c + 1) * 20] = [
            int(hx[k : k + 2], 16) for k in (1, 3, 5)
        ]
    Image.fromarray(rgb).save(path)
    return path


def photograph(path: Path, size: tuple[int, int] = (48, 48)) -> Path:
    """scikit-image's astronaut, small."""
    from skimage import data

    Image.fromarray(data.astronaut()).resize(size, Image.LANCZOS).save(path)
    return path


@dataclass(frozen=True)
class Job:
    """A written job: its G-code lines and the writer's own figures."""

    name: str
    path: Path
    lines: list[str]
    stats: GcodeStats
    settings: Settings

    @property
    def commands(self) -> list[str]:
        """The lines a host sends (comments and blank lines stripped)."""
        out = []
        for raw in self.lines:
            code = raw.split(";", 1)[0].strip()
            if code:
                out.append(code)
        return out

    @property
    def mix_commands(self) -> list[str]:
        return [c for c in self.commands if MIX_LINE.match(c)]

    @property
    def net_e_mm(self) -> float:
        return net_e_mm(self.lines)

    @property
    def pending_retraction_mm(self) -> float:
        """Retraction still pending at the end, which the writer counts as used."""
        return self.stats.filament_length_mm - self.net_e_mm

    @property
    def inlet_mm(self) -> list[float]:
        """The writer's per-inlet filament figure (as OctoPrint's analysis shows it)."""
        return [i.length_mm for i in self.stats.inlets]


def write_job(
    image: Path, out: Path, *, strategy: str, dialect: str, width_mm: float, **groups
) -> Job:
    """Slice ``image`` with the defaults, made small (see :data:`SMALL`)."""
    tree: dict = {k: dict(v) for k, v in SMALL.items()}
    tree["placement"] = {"width_mm": width_mm}
    tree["toolpath"] = {"strategy": strategy}
    tree["machine"]["dialect"] = dialect
    for group, values in groups.items():
        tree.setdefault(group, {}).update(values)
    settings = settings_from_dict(tree)
    result = convert(image, settings, out)
    lines = out.read_text(encoding="utf-8").splitlines()
    return Job(out.stem, out, lines, result.gcode, settings)
