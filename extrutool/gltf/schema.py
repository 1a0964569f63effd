"""The JSON types of a parsed glTF document, checked before anything reads it.

pygltflib turns JSON objects into its dataclasses but keeps whatever a file puts where an object,
an index or a list belongs (``"meshes": [null]``, ``"attributes": 5``, ``"count": "four"``).
Every reader would then fail somewhere deep with an AttributeError or TypeError. One walk over
the document against pygltflib's own type hints turns that into one clear line naming the place.
Ranges (indices within their arrays, counts within their buffers) are the readers' checks.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from functools import cache
from pathlib import Path

import pygltflib

from extrutool.core.errors import InputError

_MAX_DEPTH = 32  # glTF's objects nest a handful of levels; extras are not walked


@cache
def _hints(cls: type) -> dict[str, object]:
    return typing.get_type_hints(cls)


def _describe(value: object) -> str:
    if isinstance(value, (dict, list)):  # not repr'd: it may be a megabyte, nested a hundred deep
        kind = "an object of {:,} members" if isinstance(value, dict) else "an array of {:,} items"
        return kind.format(len(value))
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _finite(value: int | float) -> bool:
    """Whether a JSON number is one a double holds (a huge integer would overflow ``isfinite``)."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _is_count(value: object, raw: bool) -> bool:
    """Whether ``value`` is what glTF's integers are: a non-negative whole number. In the raw JSON
    ``4.0`` counts (JSON Schema's integers are numbers without a fraction) and ``4.5`` does not;
    pygltflib would have made both 4."""
    if isinstance(value, bool):
        return False
    if raw and isinstance(value, float):
        return math.isfinite(value) and value.is_integer() and value >= 0
    return isinstance(value, int) and value >= 0


def _check(value: object, hint: object, where: str, depth: int, raw: bool = False) -> str | None:
    """The problem with ``value`` against ``hint``, or None. ``raw``: ``value`` is the file's
    JSON (objects are dicts), not pygltflib's dataclasses."""
    if value is None:
        return None  # absent: whether it was required is the reader's question
    origin = typing.get_origin(hint)
    if origin is typing.Union:
        options = [arg for arg in typing.get_args(hint) if arg is not type(None)] or [object]
        problems = [_check(value, option, where, depth, raw) for option in options]
        return None if None in problems else problems[0]
    if hint is typing.Any or hint is object:
        return None
    if origin is dict or hint is dict:
        # extras and extensions: any JSON inside, but pygltflib reads only an object there
        ok = not raw or isinstance(value, dict)
        if ok:
            return None
        if where.endswith(".extras") or where == "extras":  # glTF allows any JSON there
            return f"{where} is {_describe(value)}: extrutool reads only extras that are objects"
        return f"{where} must be an object, not {_describe(value)}"
    if hint is bool:
        return None if isinstance(value, bool) else f"{where} must be true or false, not {_describe(value)}"
    if hint is int:  # every integer in glTF is an index, a count, an offset or a code: none is negative
        ok = _is_count(value, raw)
        return None if ok else f"{where} must be a non-negative integer, not {_describe(value)}"
    if hint is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and _finite(value)
        return None if ok else f"{where} must be a finite number, not {_describe(value)}"
    if hint is str:
        return None if isinstance(value, str) else f"{where} must be a string, not {_describe(value)}"
    if origin is list:
        if not isinstance(value, list):
            return f"{where} must be an array, not {_describe(value)}"
        (item,) = typing.get_args(hint) or (object,)
        for index, element in enumerate(value):
            if element is None:  # glTF's arrays hold no nulls
                return f"{where}[{index}] must not be null"
            problem = _check(element, item, f"{where}[{index}]", depth, raw)
            if problem:
                return problem
        return None
    if hint is pygltflib.Attributes and isinstance(value, dict):  # morph targets stay plain dicts
        if not value and where.endswith(".attributes"):  # pygltflib keeps {} as a dict, not Attributes
            return f"{where} must name at least one attribute"
        for name, index in value.items():
            problem = _check(index, int, f"{where}.{name}", depth + 1, raw)
            if problem:
                return problem
        return None
    if isinstance(hint, type):
        if not isinstance(value, dict if raw else hint):
            return f"{where} must be an object, not {_describe(value)}"
        if depth >= _MAX_DEPTH:
            return f"{where} nests too deeply"
        if dataclasses.is_dataclass(hint):
            hints = _hints(hint)
            for field in dataclasses.fields(hint):
                hint_of = hints.get(field.name, object)
                found = value.get(field.name) if raw else getattr(value, field.name, None)
                problem = _check(found, hint_of, f"{where}.{field.name}", depth + 1, raw)
                if problem:
                    return problem
        elif hint is pygltflib.Attributes:  # not a dataclass: every attribute is an accessor index
            for name, index in vars(value).items():
                problem = _check(index, int, f"{where}.{name}", depth + 1)
                if problem:
                    return problem
        return None
    return None


def check_json_types(document: object, origin: str | Path) -> None:
    """Raise an InputError naming the first value of the file's own JSON (``json.loads``'s
    result) that pygltflib would not read as glTF says: an object or array of another type (on
    which pygltflib fails with an AttributeError, which is then a bug, not the input's doing), or
    a non-integer where glTF wants an integer (pygltflib truncates a count of 4.5 to 4, which the
    Khronos validator calls a TYPE_MISMATCH)."""
    if not isinstance(document, dict):
        raise InputError(f"not a valid glTF file (its JSON is {_describe(document)}, not an object)", origin)
    problem = _check(document, pygltflib.GLTF2, "glTF", 0, raw=True)
    if problem:
        raise InputError(f"not a valid glTF file ({problem.removeprefix('glTF.')})", origin)


def check_document_types(gltf: pygltflib.GLTF2, origin: str | Path) -> None:
    """Raise an InputError naming the first value of the wrong JSON type."""
    problem = _check(gltf, pygltflib.GLTF2, "glTF", 0)
    if problem:
        raise InputError(f"not a valid glTF file ({problem.removeprefix('glTF.')})", origin)
