"""A setting without a default must be given: refused with its name, never a TypeError."""

from __future__ import annotations

import pytest

from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.errors import ConfigError


@pytest.mark.parametrize(
    "inlet, field",
    [({}, "palette.inlets[0].name"), ({"name": "Cyan"}, "palette.inlets[0].color")],
)
def test_an_inlet_without_its_required_fields_is_refused_by_name(inlet: dict, field: str) -> None:
    inlets = [inlet, {"name": "M", "color": "#e0007a"}, {"name": "Y", "color": "#ffe000"}]
    with pytest.raises(ConfigError) as err:
        settings_from_dict({"palette": {"inlets": inlets}})
    assert err.value.field == field and "is required" in str(err.value)
