"""G-code streamed straight into real Marlin (a 3-stepper mixing extruder, 16 virtual tools).

Each job is sent line by line, waiting for ``ok`` as a host does.  Then the simulated
steppers are read (SIGUSR1 -> ``SIM_POS``): each mixing stepper must have moved the
filament the writer says that inlet uses, within 1 %.  This is what the printer does with
the file, independent of the writer's and the simulator's own bookkeeping.  After each job,
``T0`` + ``G1 E10`` (the next ordinary print) must move filament 1 only, by 10 mm: the
job's end put the mixing tools back.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from firmware_jobs import (
    WIDTH_MM,
    Job,
    assert_inlet_1_only,
    photograph,
    ratios_of_last_extrusion,
    six_squares,
    write_job,
)

from harness.marlin import (
    E_STEPS_PER_MM,
    FIRMWARE_COMPLAINTS,
    STEPPER_ABS_TOLERANCE_MM,
    STEPPER_REL_TOLERANCE,
    Marlin,
)

CASES = [
    (image, strategy, dialect)
    for image in ("squares", "photo")
    for strategy in ("contour", "walk")
    for dialect in ("marlin-inplace", "marlin-vtools")
]


@pytest.fixture(scope="module")
def images(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("images")
    return {"squares": six_squares(d / "squares.png"), "photo": photograph(d / "photo.png")}


def stream_and_count(marlin: Marlin, job: Job) -> tuple[list[float], list[str]]:
    """Send the job; the filament each mixing stepper moved (mm) and every complaint."""
    before = marlin.steps()
    complaints = []
    for ex in marlin.stream(job.lines):
        complaints += [f"{ex.line} -> {a}" for a in ex.answers if FIRMWARE_COMPLAINTS.search(a)]
    # The job's end switched the heater off; the next job comes at once, so heat again now
    # (it moves no stepper) rather than wait a whole heat-up in that job's M109.
    marlin.keep_hot()
    after = marlin.steps()
    moved = [(a - b) / E_STEPS_PER_MM for a, b in zip(after.e, before.e)]
    return moved, complaints


def expected_steppers(job: Job) -> list[float]:
    """The writer's per-inlet figure less the retraction still pending at the end.

    The writer counts that retraction as used (the next print pushes it back, and OctoPrint's
    analysis counts it so); it was pulled in the job's last mix, and the job's end then put
    the mixing tools back, so the next print would push it back in filament 1.
    """
    last = ratios_of_last_extrusion(job.lines)
    pending = job.pending_retraction_mm
    return [used - pending * r for used, r in zip(job.inlet_mm, last)]


def ordinary_print_moves(marlin: Marlin) -> list[float]:
    """The user's next print from another slicer, reduced to its extrusion: ``T0``, ``G1 E10``.

    The hot end may be cooler than the job's; cold extrusion is allowed for it (the mix is
    the point).  ``G92 E0`` as every slicer's start G-code has it.
    """
    before = marlin.steps()
    for line in ("M83", "M302 P1", "T0", "G92 E0", "G1 E10 F300", "M302 P0"):
        marlin.send(line)
    after = marlin.steps()
    return [(a - b) / E_STEPS_PER_MM for a, b in zip(after.e, before.e)]


def assert_steppers_match(moved: list[float], job: Job) -> None:
    expected = expected_steppers(job)
    assert len(moved) >= len(expected), f"Marlin reports {len(moved)} mixing steppers"
    for i, (got, want) in enumerate(zip(moved, expected)):
        assert got == pytest.approx(
            want, rel=STEPPER_REL_TOLERANCE, abs=STEPPER_ABS_TOLERANCE_MM
        ), (
            f"{job.name}: stepper E{i} moved {got:.4f} mm, the writer says inlet {i} uses "
            f"{want:.4f} mm less the pending retraction (all: moved {moved}, expected "
            f"{expected}, writer {job.inlet_mm})"
        )


@pytest.mark.parametrize(("image", "strategy", "dialect"), CASES)
def test_every_stepper_moves_what_the_writer_says(
    marlin: Marlin, images: dict[str, Path], tmp_path: Path, image: str, strategy: str, dialect: str
) -> None:
    job = write_job(
        images[image],
        tmp_path / f"{image}-{strategy}-{dialect}.gcode",
        strategy=strategy,
        dialect=dialect,
        width_mm=WIDTH_MM[image],
    )
    assert job.stats.switches >= 2, "a job of one mix would not test mixing"
    moved, complaints = stream_and_count(marlin, job)
    assert not complaints, "\n".join(complaints)
    assert_steppers_match(moved, job)
    if dialect == "marlin-inplace":
        # Only T0 is ever selected: nothing for a host's tool check to drop.
        assert {c for c in job.commands if c.startswith("T")} == {"T0"}
    # The job left the printer as it booted: an ordinary print's T0 is filament 1 only.
    assert_inlet_1_only(ordinary_print_moves(marlin))


def test_redefining_the_active_tool_applies_to_the_moves_after_it_only(marlin: Marlin) -> None:
    """The fact marlin-inplace rests on, asked of the firmware directly.

    Three 10 mm extrusions are queued in mix 1:0:0; while they are still in Marlin's planner
    (not one step has been made when the redefinition arrives), T0 is redefined as 0:0:1 and
    one more extrusion follows.  The buffered moves keep their mix, the next one gets the new
    one: exactly the timing of a ``T<n>`` switch.
    """
    for line in ("M302 P1", "G28 X Y", "G90", "M83"):
        marlin.send(line, timeout_s=120)
    before = marlin.steps()
    for line in ("M163 S0 P1", "M163 S1 P0", "M163 S2 P0", "M164 S0", "T0"):
        marlin.send(line)
    for x in (50, 100, 150):
        marlin.send(f"G1 X{x} Y10 E10 F600")
    for line in ("M163 S0 P0", "M163 S1 P0", "M163 S2 P1", "M164 S0"):
        marlin.send(line)
    during = marlin.steps_now()
    marlin.send("G1 X150 Y60 E6 F600")
    after = marlin.steps()
    marlin.send("M302 P0")
    assert during.e[0] - before.e[0] < 10 * E_STEPS_PER_MM, "the moves were not buffered"
    moved = [(a - b) / E_STEPS_PER_MM for a, b in zip(after.e, before.e)]
    assert moved == [30.0, 0.0, 6.0]
