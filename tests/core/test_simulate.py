"""The simulator on small golden G-code with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from octoprint_impression.core.config import Mix, PaletteParams, Settings
from octoprint_impression.core.errors import ImpressionError, NothingToPrint
from octoprint_impression.core.simulate import (
    SimParams,
    chamber_volume_mm3,
    purge_tower,
    read_gcode,
    simulate,
)
from octoprint_impression.core.simulate.figures import PLA_DENSITY_G_MM3

AREA = math.pi * 0.875**2  # 1.75 mm filament
WIDTH, HEIGHT = 0.4, 0.2
VOL_PER_MM = WIDTH * HEIGHT  # melt per mm of line


class Job:
    """A tiny G-code writer for tests: one dialect's mix commands, lines, travels."""

    def __init__(self, dialect: str = "marlin-vtools", mixes=((1, 0, 0), (0, 1, 0))) -> None:
        self.dialect = dialect
        self.mixes = mixes
        self.x = self.y = 0.0
        self.out = ["G28", "G90", "M83"]
        if dialect == "marlin-vtools":
            for t, mix in enumerate(mixes):
                self.out += [f"M163 S{i} P{r}" for i, r in enumerate(mix)] + [f"M164 S{t}"]
        elif dialect == "reprapfirmware":
            self.out.append("T0")
        self.out += [";LAYER:0", "G1 Z0.2 F600"]

    def select(self, i: int) -> None:
        mix = self.mixes[i]
        if self.dialect == "marlin-vtools":
            self.out.append(f"T{i}")
        elif self.dialect == "marlin-direct":
            self.out.append("M165 " + " ".join(f"{c}{r}" for c, r in zip("ABC", mix)))
        elif self.dialect == "reprapfirmware":
            self.out.append("M567 P0 E" + ":".join(str(r) for r in mix))
        else:
            self.out.append("SET_MIXING_EXTRUDER FACTORS=" + ":".join(str(r) for r in mix))

    def section(self, name: str) -> None:
        self.out.append(f";MIX:{name}")

    def travel(self, x: float, y: float) -> None:
        self.out.append(f"G0 X{x} Y{y} F9000")
        self.x, self.y = x, y

    def line(self, x: float, y: float, speed: float = 40.0) -> None:
        d = math.hypot(x - self.x, y - self.y)
        self.out.append(f"G1 X{x} Y{y} E{d * VOL_PER_MM / AREA:.6f} F{speed * 60:g}")
        self.x, self.y = x, y

    def retract(self, mm: float = 4.0) -> None:
        self.out.append(f"G1 E{-mm} F2100")

    def unretract(self, mm: float = 4.0) -> None:
        self.out.append(f"G1 E{mm} F2100")

    def text(self) -> str:
        return "\n".join(self.out) + "\n"


def two_stripes(dialect: str = "marlin-vtools", ahead_mm: float = 0.0) -> str:
    """Stripe C from x=50 to 100, stripe M from 100 to 150, one continuous line;
    the M command ``ahead_mm`` before the boundary."""
    job = Job(dialect)
    job.travel(50, 100)
    job.section("C")
    job.select(0)
    if ahead_mm:
        job.line(100 - ahead_mm, 100)
        job.select(1)
    job.line(100, 100)
    job.section("M")
    if not ahead_mm:
        job.select(1)
    job.line(150, 100)
    return job.text()


@pytest.mark.parametrize("chamber", [0.0, 0.5, 2.0, 3.2])
def test_two_stripes_wrong_length_is_chamber_over_flow(chamber):
    sim = simulate(two_stripes(), params=SimParams(chamber_mm3=chamber))
    assert sim.figures["wrong_color_mm"] == pytest.approx(chamber / VOL_PER_MM, abs=1e-3)
    # The wrong stretch is the start of the M stripe, printed in C.
    dep = sim.deposit
    wrong = dep.mix[sim.wrong]
    assert set(sim.moves.mixes[m][:3] for m in wrong.tolist()) <= {(1.0, 0.0, 0.0)}


def test_switch_ahead_by_one_chamber_removes_the_wrong_colour():
    chamber = 2.0
    ahead = chamber / VOL_PER_MM  # 25 mm
    late = simulate(two_stripes(), params=SimParams(chamber_mm3=chamber))
    early = simulate(two_stripes(ahead_mm=ahead), params=SimParams(chamber_mm3=chamber))
    assert late.figures["wrong_color_mm"] == pytest.approx(ahead, abs=1e-3)
    assert early.figures["wrong_color_mm"] == pytest.approx(0.0, abs=1e-3)
    # Switching too early by half a chamber moves the error to the C stripe.
    half = simulate(two_stripes(ahead_mm=1.5 * ahead), params=SimParams(chamber_mm3=chamber))
    assert half.figures["wrong_color_mm"] == pytest.approx(0.5 * ahead, abs=1e-3)


@pytest.mark.parametrize("dialect", ["marlin-vtools", "marlin-direct", "reprapfirmware", "kalico"])
def test_every_dialect_gives_the_same_deposit(dialect):
    sim = simulate(two_stripes(dialect), params=SimParams(chamber_mm3=1.0))
    assert sim.figures["wrong_color_mm"] == pytest.approx(12.5, abs=1e-3)
    assert sim.figures["mix_switches"] == 1
    used = {sim.moves.mixes[m][:3] for m in np.unique(sim.moves.mix[sim.moves.e > 0]).tolist()}
    assert used == {(1.0, 0.0, 0.0), (0.0, 1.0, 0.0)}
    # Filament per inlet: 50 mm of line each for C and M, none for Y.
    per = sim.figures["filament_mm3"]
    assert per[0] == pytest.approx(50 * VOL_PER_MM, abs=0.05)
    assert per[1] == pytest.approx(50 * VOL_PER_MM, abs=0.05)
    assert per[2] == 0


def test_marlin_vtools_semantics():
    text = "\n".join(
        [
            "M83",
            "M163 S0 P3",  # scales are free: 3:1 is 75 / 25
            "M163 S1 P1",
            "M163 S2 P-5",  # negative clamps to 0
            "M164 S4",
            "T4",
            "G1 X10 E1",
            "T2",  # never defined: pure filament 3 at boot
            "G1 X20 E1",
            "T7",  # beyond the inlets: filament 1
            "G1 X30 E1",
            "M163 S0 P0",
            "M163 S1 P0",
            "M163 S2 P0",
            "M164 S5",  # an all-zero mix is a firmware fault, not a colour
        ]
    )
    mv = read_gcode(text)
    got = [tuple(round(v, 6) for v in mv.mixes[m][:3]) for m in mv.mix.tolist()]
    assert got == [(0.75, 0.25, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)]
    assert any("all-zero" in w for w in mv.warnings)


def test_direct_mixing_and_rrf_flow():
    mv = read_gcode("M83\nM165 B1\nG1 X5 E1\nG1 X6 A1 C1 E1\nM567 P0 E0.5:0.25:0.25\nG1 X7 E1\n")
    got = [tuple(round(v, 6) for v in mv.mixes[m][:3]) for m in mv.mix.tolist()]
    assert got == [(0, 1, 0), (0.5, 0, 0.5), (0.5, 0.25, 0.25)]
    # RepRapFirmware multiplies E by its factors: 2:1:1 feeds four times E.
    mv = read_gcode("M83\nT0\nM567 P0 E2:1:1\nG1 X5 E1\n")
    assert mv.mix_flow[mv.mix[0]] == pytest.approx(4.0)


def test_positioning_modes():
    text = "G90\nG1 X10 Y10 E5\nG1 X20 E7\nG92 E0\nG1 X30 E1\nG91\nG1 X5 E0.5\nG90\nG92 X0\nG1 X10\nM83\nG1 X11 E0.25\n"
    mv = read_gcode(text)
    np.testing.assert_allclose(mv.e, [5, 2, 1, 0.5, 0, 0.25])
    # G92 X0 at physical 35 makes logical 10 physical 45.
    np.testing.assert_allclose(mv.end[:, 0], [10, 20, 30, 35, 45, 46])


def test_retraction_travel_and_unretract_keep_the_colour_and_count():
    job = Job()
    job.travel(10, 10)
    job.section("C")
    job.select(0)
    job.line(30, 10)
    job.retract()
    job.travel(30, 50)  # 40 mm, retracted
    job.unretract()
    job.line(50, 50)
    job.travel(50, 60)  # 10 mm, NOT retracted
    job.line(60, 60)
    sim = simulate(job.text(), params=SimParams(chamber_mm3=1.0))
    f = sim.figures
    assert f["wrong_color_mm"] == 0
    assert f["travels_over_2mm"] == 2
    assert f["travels_over_2mm_unretracted"] == 1
    assert f["longest_unretracted_travel_mm"] == pytest.approx(10)
    assert f["retractions"] == 1
    assert f["travel_share"] == pytest.approx(50 / 50, abs=1e-3)


def test_print_time_without_acceleration_is_distance_over_feed():
    job = Job()
    job.travel(0, 10)
    job.select(0)
    job.line(100, 10, speed=40)  # 2.5 s
    job.line(100, 30, speed=20)  # 1 s
    job.retract()  # 4 mm at 35 mm/s
    sim = simulate(job.text())
    travel = (math.hypot(0, 10) / 150) + 0.2 / 10  # G0 at F9000, Z move at F600
    expected = 2.5 + 1.0 + 4 / 35 + travel
    assert sim.figures["time_s_no_accel"] == pytest.approx(expected, abs=0.1)
    assert sim.figures["time_s"] > sim.figures["time_s_no_accel"]


def test_render_covers_a_filled_square_in_its_colour():
    job = Job()
    job.travel(10.2, 10.2)
    job.section("C")
    job.select(0)
    for k in range(25):  # boustrophedon at the line pitch
        y = 10.2 + k * WIDTH
        if k:
            job.line(job.x, y)
        job.line(19.8 if k % 2 == 0 else 10.2, y)
    sim = simulate(job.text(), box_mm=(10.0, 10.0, 20.0, 20.0))
    top = sim.renders["top"]
    assert top.piece.shape == (80, 80)
    assert top.covered.mean() > 0.995
    assert not top.wrong.any()
    assert np.allclose(top.lab[top.covered], sim.mix_lab[sim.moves.mix[-1]])


def test_purge_tower_arithmetic():
    job = Job()
    job.travel(50, 100)
    job.section("C")
    job.select(0)
    job.line(100, 100)
    job.retract()
    job.travel(100, 120)
    job.section("M")
    job.select(1)
    job.unretract()
    job.line(50, 120)
    sim = simulate(job.text(), box_mm=(50, 99.8, 100, 120.2))
    est = purge_tower(sim, 90.0)
    assert est.switches == 1
    assert est.waste_mm3 == 90.0
    assert est.waste_g == pytest.approx(90 * PLA_DENSITY_G_MM3, abs=1e-3)
    tx, ty = est.tower_center_mm
    # One switch per layer: the tower holds 90 mm³ in one layer of 0.2 mm.
    assert est.tower_side_mm == pytest.approx(math.sqrt(90 / HEIGHT), abs=0.05)
    assert tx == pytest.approx(100 + 5 + math.sqrt(90 / HEIGHT) / 2, abs=0.05)
    assert ty == pytest.approx(110)
    detour = math.hypot(tx - 100, ty - 100) + math.hypot(tx + 90 / VOL_PER_MM - 100, ty - 120) - 20
    assert est.extra_travel_mm == pytest.approx(detour, abs=0.2)
    # At least the purge line (1125 mm at 40 mm/s) and the detour at travel speed.
    assert est.extra_time_s >= 90 / VOL_PER_MM / 40 + detour / 150 - 0.1
    assert est.time_s == pytest.approx(est.ours_time_s + est.extra_time_s, abs=0.2)


def test_default_chamber_volume():
    s = Settings()
    assert chamber_volume_mm3(s) == pytest.approx(35 * 0.2 * 0.4 * 0.2)
    from octoprint_impression.core.config import settings_from_dict

    s = settings_from_dict({"switch_ahead": {"transition_volume_mm3": 42}})
    assert chamber_volume_mm3(s) == 42


def test_measured_colour_wins_and_inlet_mismatch_is_an_error():
    measured = Settings(
        palette=PaletteParams(
            mixes=(Mix("C", (1, 0, 0), measured_color="lab(50, 0, 0)"), Mix("M", (0, 1, 0)))
        )
    )
    sim = simulate(two_stripes(), measured)
    c = sim.moves.mixes.index((1.0, 0, 0, 0, 0, 0))
    np.testing.assert_allclose(sim.mix_lab[c], [50, 0, 0])
    with pytest.raises(ImpressionError, match="inlets"):
        simulate("M83\nM165 A1 D1\nG1 X5 E1\n".replace("M83", "M83\n;LAYER:0"))


def test_nothing_extruded():
    with pytest.raises(NothingToPrint):
        simulate("G28\nG1 X10 Y10\n")


def test_mix_switched_during_a_retracted_travel_lags_by_one_chamber():
    """Retraction and unretraction move the same melt back and forth: the
    new mix reaches the bed one chamber volume after the next path starts."""
    job = Job()
    job.travel(50, 100)
    job.section("C")
    job.select(0)
    job.line(100, 100)
    job.retract()
    job.travel(100, 110)
    job.section("M")
    job.select(1)
    job.unretract()
    job.line(150, 110)
    sim = simulate(job.text(), params=SimParams(chamber_mm3=1.5))
    assert sim.figures["wrong_color_mm"] == pytest.approx(1.5 / VOL_PER_MM, abs=1e-3)


@pytest.mark.parametrize("pitch", [0.4, 0.47, 0.566, 0.8])
@pytest.mark.parametrize("angle", [0.0, 45.0, 30.0])
def test_rasterised_lines_cover_width_over_pitch(pitch, angle):
    """Parallel 0.4 mm lines at a pitch cover width/pitch of the area, at any
    angle: the coverage figure measures the toolpath, not the raster."""
    from octoprint_impression.core.simulate import Grid, rasterise

    grid = Grid.around(0, 0, 20, 20, 8.0)
    t = np.radians(angle)
    u, n = np.array([np.cos(t), np.sin(t)]), np.array([-np.sin(t), np.cos(t)])
    offsets = np.arange(-30, 30, pitch)
    centre = np.array([10.0, 10.0])
    a = centre + offsets[:, None] * n - 40 * u
    b = centre + offsets[:, None] * n + 40 * u
    img = rasterise(grid, a, b, np.full(len(offsets), WIDTH), np.arange(len(offsets)))
    inner = img[20:-20, 20:-20] >= 0
    assert inner.mean() == pytest.approx(min(1.0, WIDTH / pitch), abs=0.02)


def test_purge_tower_goes_left_when_the_right_is_full_and_no_switch_costs_nothing():
    job = Job()
    job.travel(120, 100)
    job.section("C")
    job.select(0)
    job.line(190, 100)
    job.retract()
    job.travel(190, 110)
    job.section("M")
    job.select(1)
    job.unretract()
    job.line(120, 110)
    sim = simulate(job.text(), box_mm=(120, 99.8, 190, 110.2))
    est = purge_tower(sim, 60.0, bed_mm=(200, 200))
    assert est.fits_bed and est.tower_center_mm[0] < 120 - 5
    one = Job()
    one.travel(10, 10)
    one.section("C")
    one.select(0)
    one.line(50, 10)
    alone = purge_tower(simulate(one.text()), 90.0)
    assert (alone.switches, alone.waste_mm3, alone.extra_time_s, alone.time_ratio) == (0, 0, 0, 1)


def test_a_run_of_moves_reads_as_line_by_line_whatever_its_words():
    # Runs of plain moves are parsed in one go; exponents, tabs, lower case and
    # a malformed number must come out as each line alone would read them.
    run = ["G1 X1E-3 Y2 F600", "g1\tx3 y4 e0.5", "G1 X5 Y6 E0.25 ; comment", "G0 X7 Y8"]
    alone = [read_gcode(["G90", "M83", *run[: i + 1]]) for i in range(len(run))]
    moves = read_gcode(["G90", "M83", *run])
    assert np.allclose(moves.end[:, :2], [[0.001, 2], [3, 4], [5, 6], [7, 8]])
    assert np.allclose(moves.e, [0, 0.5, 0.25, 0])
    for i, one in enumerate(alone):
        assert np.array_equal(moves.end[i], one.end[-1]) and moves.e[i] == one.e[-1]
    bad = read_gcode(["G90", "M83", "G1 X1 Y1", "G1 X1.5.3 Y2", "G1 X3 Y3"])
    assert np.allclose(bad.end[-1, :2], [3, 3])
