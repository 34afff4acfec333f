"""The formatter's run of G1 moves, built on arrays, against the line-by-line text."""

from __future__ import annotations

import io

import numpy as np

from octoprint_impression.core.gcode.format import GcodeFormatter, format_e, format_xyz


def _one_by_one(x, y, e, feed, start=(None, None, None)) -> str:
    """The text G1 moves have, word by word with format_number (the reference)."""
    out, (px, py, pf) = [], start
    for xv, yv, ev, fv in zip(x, y, e, feed):
        if xv == px and yv == py:
            continue
        line = "G1"
        line += " X" + format_xyz(xv) if xv != px else ""
        line += " Y" + format_xyz(yv) if yv != py else ""
        line += " E" + format_e(ev) if ev != 0.0 else ""
        line += f" F{fv}" if fv != pf else ""
        out.append(line + "\n")
        px, py, pf = xv, yv, fv
    return "".join(out)


def test_run_of_moves_is_written_as_line_by_line() -> None:
    rng = np.random.default_rng(3)
    n = 20_000
    x = np.round(rng.uniform(-5.0, 320.0, n), 3)
    y = np.round(rng.uniform(-5.0, 320.0, n), 3)
    x[::5], y[::7] = np.round(x[::5], 1), np.round(y[::7])  # trailing zeros to drop
    x[1::9] = x[0::9][: len(x[1::9])]  # repeated axes and dropped moves
    y[2::11] = 0.0
    x[3::13] = -0.0
    # E as the writer makes it (differences of a rounded running total), wipes' shares,
    # zeros, values that round to zero and half-way values.
    e = np.diff(np.round(np.cumsum(rng.uniform(0, 0.08, n + 1)), 5))
    e[::17] = -rng.uniform(0, 2, len(e[::17]))
    e[::19] = 0.0
    e[5::23] = 4e-6
    e[6::29] = 0.000125
    e[7::31] = 1234.5
    feed = rng.choice([600, 1200, 1200, 1200, 9000], n)
    sink = io.StringIO()
    f = GcodeFormatter(sink)
    for start in range(0, n, 997):  # several runs, each from where the last ended
        s = slice(start, start + 997)
        f.g1_xy(x[s], y[s], e[s], feed[s])
    expected = _one_by_one(x.tolist(), y.tolist(), e.tolist(), feed.tolist())
    assert sink.getvalue() == expected
    assert f.lines == expected.count("\n")
    assert f.bytes == len(expected)


def test_a_value_beyond_the_digits_is_still_written() -> None:
    """A run too long for line by line with one number too large for the arrays."""
    x = [1.5 + k for k in range(60)] + [123456789.25]
    sink = io.StringIO()
    f = GcodeFormatter(sink)
    f.g1_xy(x, [2.0] * 61, [0.1] + [0.0] * 60, [1200] * 61)
    lines = sink.getvalue().splitlines()
    assert lines[0] == "G1 X1.5 Y2 E0.1 F1200"
    assert lines[1] == "G1 X2.5"
    assert lines[-1] == "G1 X123456789.25"
    assert len(lines) == 61
