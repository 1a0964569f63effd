"""UnwrapOptions check themselves when made (the API and the CLI get the same errors), and what
unwrapping reports is built by field name."""

from __future__ import annotations

import dataclasses

import pytest

import extrutool
from extrutool.unwrap.options import MAX_RESOLUTION, UnwrapOptions
from extrutool.unwrap.unwrap import UnwrappedPrimitive


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"resolution": 0}, "atlas resolution"),
        ({"resolution": MAX_RESOLUTION + 1}, "atlas resolution"),
        ({"padding": 300}, "padding"),
        ({"texels_per_unit": -1.0}, "texels per unit"),
        ({"texels_per_unit": float("nan")}, "texels per unit"),
        ({"time_limit_s": 0.0}, "time limit"),
    ],
)
def test_unwrap_options_are_checked_when_made(changes, message):
    with pytest.raises(extrutool.UsageError, match=message):
        UnwrapOptions(**changes)
    with pytest.raises(extrutool.UsageError, match=message):
        dataclasses.replace(UnwrapOptions(), **changes)


def test_an_unwrap_report_is_built_by_name():
    """Nine fields of which seven are numbers: made positionally, two swapped would go unseen."""
    fields = dict(name="box/0", triangles=12, vertices_before=8, vertices_after=14, charts=6, uv_set="TEXCOORD_1")
    fields |= dict(dropped_triangles=0, seconds=0.1, utilization=0.5)
    assert UnwrappedPrimitive(**fields).vertices_after == 14
    with pytest.raises(TypeError):
        UnwrappedPrimitive(*fields.values())
