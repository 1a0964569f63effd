"""Argument types and option groups the commands share.

A type here checks what a flag's text says (three numbers, a positive count), so a slip names its
flag; the library checks what the values mean (an eye that is not the target, a padding that fits
the resolution) and is where the rules and defaults live. This module is imported before any
command runs: it imports nothing heavy, and the defaults it shows come from light library modules.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from extrutool.core.errors import UsageError
from extrutool.core.limits import DEFAULT_LIMITS, LIMIT_OPTIONS
from extrutool.core.march import MAX_STEPS_LIMIT
from extrutool.unwrap.options import (
    DEFAULT_PADDING,
    DEFAULT_RESOLUTION,
    DEFAULT_TIME_LIMIT_S,
    MAX_RESOLUTION,
    UnwrapOptions,
)


def field_default(cls: type, name: str) -> Any:
    """The default of field ``name`` of the library's dataclass ``cls`` (so the CLI never restates it)."""
    for field in dataclasses.fields(cls):
        if field.name == name:
            if field.default is not dataclasses.MISSING:
                return field.default
            if field.default_factory is not dataclasses.MISSING:
                return field.default_factory()
            break
    raise LookupError(f"{cls.__name__}.{name} has no default")


# Number lists: vectors, directions, colours, tiles. A value may start with a minus sign (--eye
# -1,2,3): the parser reads any word that starts like a negative number as a value (main._Parser).


def floats(text: str, count: int, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"invalid {what} {text!r}: expected {count} comma-separated numbers")
    return values


def vector(text: str) -> tuple[float, float, float]:
    return floats(text, 3, "vector X,Y,Z")  # type: ignore[return-value]


def direction(text: str) -> tuple[float, float, float]:
    values = vector(text)
    if not any(values):
        raise argparse.ArgumentTypeError(f"invalid direction {text!r}: it must not be zero")
    return values


def color(text: str) -> tuple[float, float, float]:
    values = floats(text, 3, "colour R,G,B")
    if not all(0.0 <= v <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"invalid colour {text!r}: each component must be in [0, 1]")
    return values  # type: ignore[return-value]


def tiles(text: str) -> tuple[float, float]:
    values = floats(text, 2, "tiles U,V")
    if min(values) <= 0:
        raise argparse.ArgumentTypeError(f"invalid tiles {text!r}: both counts must be positive")
    return values  # type: ignore[return-value]


def size(text: str) -> tuple[int, int]:
    """WIDTHxHEIGHT in pixels, each side within what an image may have."""
    from extrutool.core.images import MAX_IMAGE_SIDE  # only when the flag is given

    try:
        width, height = (int(p) for p in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid size {text!r}: expected WIDTHxHEIGHT, e.g. 512x512") from None
    if not (1 <= width <= MAX_IMAGE_SIDE and 1 <= height <= MAX_IMAGE_SIDE):
        raise argparse.ArgumentTypeError(f"invalid size {text!r}: each side must be 1 to {MAX_IMAGE_SIDE} pixels")
    return width, height


def size_text(value: tuple[int, int]) -> str:
    return f"{value[0]}x{value[1]}"


def bounded(convert: Callable[[str], float], valid: Callable[[float], bool], requirement: str) -> Callable[[str], Any]:
    """An argparse type: ``convert`` the text, then insist on ``valid``."""

    def parse(text: str) -> float:
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid value {text!r}") from None
        if not valid(value):
            raise argparse.ArgumentTypeError(f"{requirement}, got {text!r}")
        return value

    return parse


positive = bounded(float, lambda v: math.isfinite(v) and v > 0, "must be a positive number")
non_negative = bounded(float, lambda v: math.isfinite(v) and v >= 0, "must be zero or a positive number")
fraction = bounded(float, lambda v: 0.0 <= v < 1.0, "must be in [0, 1)")
count = bounded(int, lambda v: v >= 0, "must be zero or a positive integer")
steps = bounded(int, lambda v: 1 <= v <= MAX_STEPS_LIMIT, f"must be between 1 and {MAX_STEPS_LIMIT}")


def require_suffix(path: Path, suffixes: tuple[str, ...]) -> None:
    if path.suffix.lower() not in suffixes:
        raise UsageError(f"output must be a {' or '.join(suffixes)} file", path)


# Input limits: the flags of every command that reads inputs.

_limit_value = bounded(int, lambda v: v >= 1, "must be a positive integer")


def add_limit_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group(
        "input limits", "what an input may make extrutool allocate, checked before it does (untrusted assets)"
    )
    for option in LIMIT_OPTIONS:
        default = getattr(DEFAULT_LIMITS, option.field) // option.scale
        group.add_argument(
            option.flag, type=_limit_value, default=None, metavar="N", help=f"{option.help} (default {default:,})"
        )


def limits_from(args: argparse.Namespace) -> dict[str, int]:
    """The limits the flags change (none for a command without them), for ``limits_in_effect``."""
    return {
        option.field: value * option.scale
        for option in LIMIT_OPTIONS
        if (value := getattr(args, option.flag.lstrip("-").replace("-", "_"), None)) is not None
    }


# Unwrapping: the options of 'unwrap' and of 'apply --unwrap'.

_resolution = bounded(int, lambda v: 1 <= v <= MAX_RESOLUTION, f"must be between 1 and {MAX_RESOLUTION}")


def add_unwrap_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("unwrapping (xatlas)")
    group.add_argument(
        "--resolution",
        type=_resolution,
        default=DEFAULT_RESOLUTION,
        metavar="N",
        help="atlas texels per side (default %(default)s)",
    )
    group.add_argument(
        "--padding",
        type=count,
        default=DEFAULT_PADDING,
        metavar="N",
        help="texels between charts, at most a quarter of the resolution (default %(default)s)",
    )
    group.add_argument(
        "--texels-per-unit",
        type=non_negative,
        default=field_default(UnwrapOptions, "texels_per_unit"),
        metavar="T",
        help="texel density per scene unit (default %(default)s: fill the resolution)",
    )
    group.add_argument(
        "--time-limit",
        type=positive,
        default=DEFAULT_TIME_LIMIT_S,
        metavar="S",
        help="stop xatlas after this many seconds (default %(default)s)",
    )


def unwrap_options(args: argparse.Namespace) -> UnwrapOptions:
    return UnwrapOptions(
        resolution=args.resolution,
        padding=args.padding,
        texels_per_unit=args.texels_per_unit,
        replace=getattr(args, "replace_uvs", False),
        time_limit_s=args.time_limit,
    )
