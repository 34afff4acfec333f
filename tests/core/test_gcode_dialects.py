"""Mix commands per firmware: syntax, normalisation, virtual-tool limits."""

from __future__ import annotations

import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from octoprint_impression.core.colorplan.model import PlanMix
from octoprint_impression.core.config import Inlet, Mix, PaletteParams, Settings, settings_from_dict
from octoprint_impression.core.errors import ConfigError
from octoprint_impression.core.gcode.dialects import get_dialect, normalised_ratios


def _mixes(*ratios):
    return tuple(
        PlanMix(Mix(f"m{i}", tuple(float(v) for v in r)), (50.0, 0.0, 0.0), "#808080")
        for i, r in enumerate(ratios)
    )


def _settings(dialect, **machine):
    return settings_from_dict({"machine": {"dialect": dialect, **machine}})


@given(
    st.lists(st.floats(0, 100, allow_nan=False), min_size=2, max_size=5).filter(
        lambda r: sum(r) > 1e-3
    )
)
def test_normalised_ratios_sum_to_one_in_thousandths_and_stay_close(ratios):
    out = normalised_ratios(ratios)
    assert sum(round(v * 1000) for v in out) == 1000
    total = sum(ratios)
    for got, raw in zip(out, ratios):
        assert abs(got - raw / total) <= 0.001 + 1e-12
        assert got >= 0


def test_an_all_zero_mix_is_refused():
    with pytest.raises(ConfigError):
        normalised_ratios((0.0, 0.0, 0.0))


def test_marlin_vtools_defines_every_mix_once_then_switches_with_t():
    d = get_dialect(_mixes((1, 0, 0), (1, 1, 0), (1, 2, 1)), _settings("marlin-vtools"))
    assert d.preamble() == [
        "M163 S0 P1",
        "M163 S1 P0",
        "M163 S2 P0",
        "M164 S0",
        "M163 S0 P0.5",
        "M163 S1 P0.5",
        "M163 S2 P0",
        "M164 S1",
        "M163 S0 P0.25",
        "M163 S1 P0.5",
        "M163 S2 P0.25",
        "M164 S2",
    ]
    assert d.select(2) == ["T2"]


def test_marlin_vtools_numbers_tools_from_first_vtool_and_refuses_more_than_16():
    d = get_dialect(_mixes((1, 0, 0), (0, 1, 0)), _settings("marlin-vtools", first_vtool=4))
    assert d.select(0) == ["T4"] and "M164 S5" in d.preamble()
    many = _mixes(*[(1, i, 0) for i in range(17)])
    with pytest.raises(ConfigError, match="16"):
        get_dialect(many, _settings("marlin-vtools"))
    with pytest.raises(ConfigError, match="first_vtool"):
        get_dialect(_mixes((1, 0, 0), (0, 1, 0)), _settings("marlin-vtools", first_vtool=15))


SYNTAX = {
    "marlin-direct": re.compile(r"^M165 A(\d(\.\d{1,3})?) B(\d(\.\d{1,3})?) C(\d(\.\d{1,3})?)$"),
    "reprapfirmware": re.compile(r"^M567 P0 E(\d(\.\d{1,3})?):(\d(\.\d{1,3})?):(\d(\.\d{1,3})?)$"),
    "kalico": re.compile(
        r"^SET_MIXING_EXTRUDER FACTORS=(\d(\.\d{1,3})?):(\d(\.\d{1,3})?):(\d(\.\d{1,3})?)$"
    ),
}


@pytest.mark.parametrize("dialect", sorted(SYNTAX))
def test_direct_dialects_write_normalised_factors_in_their_syntax(dialect):
    d = get_dialect(_mixes((2, 1, 1), (0, 0, 3)), _settings(dialect))
    for i, expected in enumerate([(0.5, 0.25, 0.25), (0.0, 0.0, 1.0)]):
        (line,) = d.select(i)
        m = SYNTAX[dialect].match(line)
        assert m, line
        factors = tuple(float(m.group(g)) for g in (1, 3, 5))
        assert factors == expected
    assert d.preamble() == (["T0"] if dialect == "reprapfirmware" else [])


def test_marlin_direct_uses_one_letter_per_inlet_for_five_inlets():
    palette = PaletteParams(
        inlets=tuple(Inlet(n, "#808080") for n in "CMYKW"),
        mixes=(Mix("x", (1, 1, 0, 0, 2)),),
    )
    settings = Settings(palette=palette, machine=_settings("marlin-direct").machine)
    d = get_dialect(_mixes((1, 1, 0, 0, 2)), settings)
    assert d.select(0) == ["M165 A0.25 B0.25 C0 D0 H0.5"]


def test_a_mix_with_the_wrong_number_of_ratios_is_refused():
    with pytest.raises(ConfigError, match="ratios"):
        get_dialect(_mixes((1, 0)), Settings())
