"""A batch plan: the TOML file ``extrutool batch`` runs, checked whole before any work starts.

A plan is ``[defaults]`` (optional) and one or more ``[[job]]`` tables. A job names its meshes
(``input``: a file or a glob, relative to the plan's folder), the map to apply (``map``) or a
shape to bake (``shape``, with ``bake`` options), every ``apply`` option by its long name
(``depth``, ``tiles``, ``max_steps``, ...), and whether to ``preview`` and ``validate`` each
output. Each mesh a job matches is one unit of work (a :class:`Job`). The fields are declared
once here, in :data:`JOB_FIELDS`, :data:`BAKE_FIELDS` and :data:`PREVIEW_FIELDS`; the library's
functions hold the defaults, so a field left out is the library's default, as on the command line.

Every mistake is a :class:`PlanError` naming the plan, the job and the field, raised while the
plan is read: nothing has been baked or written by then.
"""

from __future__ import annotations

import difflib
import glob
import hashlib
import json
import math
import os
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

from extrutool.baking.bake import DEFAULT_MAX_DISTANCE, DEFAULT_THRESHOLD
from extrutool.baking.extrusion_map import DISTANCE_METHODS, PNG_BITS
from extrutool.core.errors import UsageError
from extrutool.core.limits import LIMIT_OPTIONS
from extrutool.core.march import MAX_STEPS_LIMIT
from extrutool.gltf.extras import CHART_MODES
from extrutool.render.features import DEBUG_VIEWS, MAX_LIGHTS, MAX_REFINE_STEPS, TECHNIQUES, WALL_NORMALS
from extrutool.unwrap.options import MAX_RESOLUTION

#: The mesh files a job may name (what ``extrutool apply`` reads).
MESH_SUFFIXES = (".glb", ".gltf", ".obj", ".ply", ".stl")
#: The folder inside the output folder that holds the bake cache, the job records and the lock.
CACHE_FOLDER = ".extrutool-cache"
#: What a job's ``output`` is when the plan does not say: the input's file name without suffix.
DEFAULT_OUTPUT = "{stem}"


class PlanError(UsageError):
    """A plan that cannot run: one line naming the plan, the job and the field (exit status 2)."""


class _Bad(Exception):
    """A field's value is wrong; the reader adds the plan, the job and the field's name."""


# Value checkers: each takes the TOML value and returns it converted, or raises _Bad.


def _boolean(value: Any) -> bool:
    if not isinstance(value, bool):
        raise _Bad(f"must be true or false, got {_shown(value)}")
    return value


def _number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _Bad(f"must be a number, got {_shown(value)}")
    return float(value)


def _positive(value: Any) -> float:
    if (number := _number(value)) <= 0:
        raise _Bad(f"must be a positive number, got {_shown(value)}")
    return number


def _non_negative(value: Any) -> float:
    if (number := _number(value)) < 0:
        raise _Bad(f"must be zero or a positive number, got {_shown(value)}")
    return number


def _integer(low: int, high: int | None = None) -> Callable[[Any], int]:
    def check(value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
            span = f"from {low} to {high}" if high is not None else f"at least {low}"
            raise _Bad(f"must be an integer {span}, got {_shown(value)}")
        return value

    return check


def _choice(options: tuple[str, ...] | Mapping[str, Any]) -> Callable[[Any], str]:
    names = tuple(options)

    def check(value: Any) -> str:
        if value not in names:
            raise _Bad(f"must be one of {', '.join(names)}, got {_shown(value)}")
        return value

    return check


def _integer_choice(options: tuple[int, ...]) -> Callable[[Any], int]:
    def check(value: Any) -> int:
        if isinstance(value, bool) or value not in options:
            raise _Bad(f"must be one of {', '.join(map(str, options))}, got {_shown(value)}")
        return value

    return check


def _numbers(count: int, what: str, check: Callable[[Any], float] = _number) -> Callable[[Any], tuple[float, ...]]:
    def convert(value: Any) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != count:
            raise _Bad(f"must be {what}, a list of {count} numbers, got {_shown(value)}")
        return tuple(check(item) for item in value)

    return convert


def _unit_interval(value: Any) -> float:
    if not 0.0 <= (number := _number(value)) <= 1.0:
        raise _Bad(f"each component must be in [0, 1], got {_shown(value)}")
    return number


def _fraction(value: Any) -> float:
    if not 0.0 <= (number := _number(value)) < 1.0:
        raise _Bad(f"must be in [0, 1), got {_shown(value)}")
    return number


def _direction(value: Any) -> tuple[float, ...]:
    vector = _numbers(3, "a direction [x, y, z]")(value)
    if not any(vector):
        raise _Bad("must not be the zero vector")
    return vector


def _lights(value: Any) -> tuple[tuple[float, ...], ...]:
    """One direction [x, y, z], or a list of up to MAX_LIGHTS of them."""
    if isinstance(value, list) and value and all(isinstance(item, list) for item in value):
        if len(value) > MAX_LIGHTS:
            raise _Bad(f"at most {MAX_LIGHTS} lights, got {len(value)}")
        return tuple(_direction(item) for item in value)
    return (_direction(value),)


def _size(value: Any) -> tuple[int, int]:
    """ "WxH" as the preview command takes it, or [w, h]."""
    from extrutool.core.images import MAX_IMAGE_SIDE

    if isinstance(value, str):
        try:
            parts = [int(p) for p in value.lower().split("x")]
        except ValueError:
            parts = []
    elif isinstance(value, list) and all(isinstance(p, int) and not isinstance(p, bool) for p in value):
        parts = list(value)
    else:
        parts = []
    if len(parts) != 2 or not all(1 <= p <= MAX_IMAGE_SIDE for p in parts):
        raise _Bad(f'must be "WIDTHxHEIGHT" or [width, height], each 1 to {MAX_IMAGE_SIDE}, got {_shown(value)}')
    return parts[0], parts[1]


def _text(value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise _Bad(f"must be a non-empty string, got {_shown(value)}")
    return value


#: What ``validate`` may be: the strictness a job's outputs are validated with.
VALIDATE_MODES = (True, False, "errors")


def _validate_mode(value: Any) -> bool | str:
    if value not in VALIDATE_MODES or (not isinstance(value, bool) and value != "errors"):
        raise _Bad(f'must be true, false or "errors", got {_shown(value)}')
    return value


def _paths(value: Any) -> tuple[str, ...]:
    items = value if isinstance(value, list) else [value]
    if not items or not all(isinstance(item, str) and item for item in items):
        raise _Bad(f"must be a path or glob, or a list of them, got {_shown(value)}")
    return tuple(items)


def _materials(value: Any) -> tuple[str, ...] | dict[str, str]:
    """Names (``["body"]``), or name = tile for an atlas map (``{ body = "bricks" }``)."""
    if isinstance(value, dict) and value and all(isinstance(t, str) and t for t in value.values()):
        return dict(value)
    if isinstance(value, str):
        value = [value]
    if isinstance(value, list) and value and all(isinstance(name, str) and name for name in value):
        return tuple(value)
    raise _Bad(f'must be a list of material names or a table of name = "tile", got {_shown(value)}')


def _shown(value: Any) -> str:
    text = json.dumps(value) if isinstance(value, str | list | dict | bool) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


@dataclass(frozen=True)
class PlanField:
    """One field of a plan table: how its value is checked, and what it is."""

    check: Callable[[Any], Any]
    help: str


#: The options of ``extrutool bake`` a job's ``bake`` table takes, by their long names.
BAKE_FIELDS: dict[str, PlanField] = {
    "threshold": PlanField(_fraction, f"shape above this level (default {DEFAULT_THRESHOLD})"),
    "max_distance": PlanField(_positive, f"texels the B channel's 1.0 stands for (default {DEFAULT_MAX_DISTANCE:g})"),
    "bits": PlanField(_integer_choice(PNG_BITS), "PNG bits per channel of the cached map (default 8)"),
    "edt": PlanField(_choice(("auto", *DISTANCE_METHODS)), "distance method (default auto)"),
    "tileable": PlanField(_boolean, "periodic distances: the map tiles without a seam"),
    "invert": PlanField(_boolean, "bake the shape's complement (engraved on a floor)"),
}

#: The options of ``extrutool preview`` a job's ``preview`` table takes, by their long names.
PREVIEW_FIELDS: dict[str, PlanField] = {
    "size": PlanField(_size, 'image size, "WxH" or [w, h]'),
    "eye": PlanField(_numbers(3, "a point [x, y, z]"), "camera position (default: frames the asset)"),
    "target": PlanField(_numbers(3, "a point [x, y, z]"), "point looked at (default: the asset's centre)"),
    "up": PlanField(_direction, "up direction"),
    "fov": PlanField(_positive, "vertical field of view in degrees"),
    "light": PlanField(_lights, f"direction towards a light, or a list of up to {MAX_LIGHTS}"),
    "shadows": PlanField(_boolean, "self-shadowing"),
    "refine": PlanField(_integer(0, MAX_REFINE_STEPS), "bisection steps refining each hit"),
    "technique": PlanField(_choice(TECHNIQUES), "march technique"),
    "wall_normals": PlanField(_choice(WALL_NORMALS), "where wall normals come from"),
    "max_steps": PlanField(_integer(1, MAX_STEPS_LIMIT), "march step budget for the preview"),
    "debug": PlanField(_choice(DEBUG_VIEWS), "a debug view instead of the shading"),
}
#: Plan names of preview options -> RenderOptions field names (the rest are the same).
_RENDER_OPTION_NAMES = {"fov": "fov_deg", "refine": "refine_steps"}

#: The options of ``extrutool apply`` a job takes, by their long names.
APPLY_FIELDS: dict[str, PlanField] = {
    "depth": PlanField(_positive, "extrusion depth in scene units (metres); required"),
    "tiles": PlanField(_numbers(2, "[u, v]", _positive), "map repetitions over the UV square"),
    "outward": PlanField(_non_negative, "outward extrusion, in texels"),
    "max_steps": PlanField(_integer(1, MAX_STEPS_LIMIT), "march step budget"),
    "material": PlanField(_materials, "materials to extrude (default: every one); a table for an atlas map"),
    "uv_set": PlanField(_integer(0, 7), "TEXCOORD set the map uses"),
    "unwrap": PlanField(_boolean, "unwrap with xatlas first"),
    "resolution": PlanField(_integer(1, MAX_RESOLUTION), "with unwrap: atlas texels per side"),
    "padding": PlanField(_integer(0), "with unwrap: texels between charts"),
    "texels_per_unit": PlanField(_non_negative, "with unwrap: texel density per scene unit"),
    "time_limit": PlanField(_positive, "with unwrap: seconds xatlas may take"),
    "floor": PlanField(_boolean, "a floor at the extrusion depth"),
    "charts": PlanField(_choice(CHART_MODES), "chart maps: auto, on or off"),
    "no_normal_map": PlanField(_boolean, "no fallback normal map"),
    "double_sided": PlanField(_boolean, "draw back faces too"),
    "color": PlanField(_numbers(3, "[r, g, b]", _unit_interval), "base colour"),
}

#: The input limits (``--max-image-pixels`` ...) as job fields, by their long names.
_LIMITS_BY_NAME = {option.flag.removeprefix("--").replace("-", "_"): option for option in LIMIT_OPTIONS}
LIMIT_FIELDS: dict[str, PlanField] = {
    name: PlanField(_integer(1), option.help) for name, option in _LIMITS_BY_NAME.items()
}

#: Every field of a ``[[job]]`` table (and of ``[defaults]``).
JOB_FIELDS: dict[str, PlanField] = {
    "input": PlanField(_paths, "mesh file or glob (or a list), relative to the plan's folder"),
    "shape": PlanField(_text, "shape image to bake, relative to the plan's folder"),
    "map": PlanField(_text, "extrusion map to apply, relative to the plan's folder"),
    "output": PlanField(
        _text,
        'output path in OUTDIR without suffix: "{stem}" is the input\'s name, "{dir}" its folder (default "{stem}")',
    ),
    "bake": PlanField(lambda v: v, "bake options for shape (a table)"),
    "preview": PlanField(lambda v: v, "true, or preview options (a table)"),
    "validate": PlanField(
        _validate_mode,
        'validate each output: true (no errors and no warnings, as extrutool validate) or "errors" (warnings allowed)',
    ),
    **APPLY_FIELDS,
    **LIMIT_FIELDS,
}


@dataclass(frozen=True)
class BakeSpec:
    """A shape to bake and how: its content address is :attr:`key`."""

    shape: Path
    options: tuple[tuple[str, Any], ...]  # bake() keyword arguments, sorted
    bits: int
    key: str  # digest of the shape's bytes, the options and the extrutool version
    shape_digest: str  # SHA-256 of the shape's bytes as the plan was read ("": unreadable then)

    @property
    def cache_name(self) -> str:
        return f"{self.key}.png"


@dataclass(frozen=True)
class Job:
    """One mesh of one plan job: what to read, what to apply, what to write."""

    number: int  # the [[job]] table's position in the plan, from 1
    input: Path
    shown: str  # the input as the plan's folder names it ("meshes/crate.obj"), for messages
    output: PurePosixPath  # relative to OUTDIR, without suffix
    map: Path | None  # a map file, or None when ``bake`` gives it
    bake: BakeSpec | None
    apply: tuple[tuple[str, Any], ...]  # apply() keyword arguments, sorted
    preview: tuple[tuple[str, Any], ...] | None  # RenderOptions fields, or None for no preview
    validate: bool | str  # False, True (no errors, no warnings) or "errors" (no errors)
    limits: tuple[tuple[str, int], ...]  # Limits fields in effect while the job runs

    @property
    def label(self) -> str:
        return f"job {self.number} {self.shown}"


@dataclass(frozen=True)
class Plan:
    """A checked plan: its jobs, one per mesh, and the distinct bakes they need."""

    path: Path
    jobs: tuple[Job, ...]
    bakes: tuple[BakeSpec, ...] = field(default=())


def load_plan(path: str | os.PathLike[str], out: str | os.PathLike[str]) -> Plan:
    """Read and check the plan at ``path`` for a batch into ``out``; raise :class:`PlanError`."""
    plan_path = Path(path)
    try:
        text = plan_path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlanError("no such plan file", plan_path) from None
    except IsADirectoryError:
        raise PlanError("the plan is a folder, not a TOML file", plan_path) from None
    except UnicodeDecodeError:
        raise PlanError("the plan is not UTF-8 text", plan_path) from None
    except OSError as error:
        raise PlanError(f"cannot read the plan ({error.strerror})", plan_path) from None
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise PlanError(f"not valid TOML: {error}", plan_path) from None
    return _Reader(plan_path, Path(out)).read(document)


class _Reader:
    def __init__(self, path: Path, out: Path) -> None:
        self.path = path
        self.folder = path.resolve().parent
        self.out = out.resolve()

    def fail(self, where: str, message: str) -> PlanError:
        return PlanError(f"{where}: {message}", self.path)

    def read(self, document: dict[str, Any]) -> Plan:
        unknown = sorted(set(document) - {"defaults", "job"})
        if unknown:
            raise self.fail(f"top level: {unknown[0]!r}", "unknown table (a plan has [defaults] and [[job]] tables)")
        defaults = document.get("defaults", {})
        if not isinstance(defaults, dict):
            raise self.fail("defaults", "must be a table: [defaults]")
        tables = document.get("job")
        if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
            raise self.fail("job", "the plan needs at least one [[job]] table")
        checked_defaults = self.fields(defaults, "defaults")
        jobs: list[Job] = []
        bakes: dict[str, BakeSpec] = {}
        for number, table in enumerate(tables, start=1):
            where = f"job {number}"
            merged = self.merge(checked_defaults, self.fields(table, where))
            for job in self.jobs(number, where, merged):
                jobs.append(job)
                if job.bake is not None:
                    bakes.setdefault(job.bake.key, job.bake)
        self.check_clashes(jobs)
        return Plan(self.path, tuple(jobs), tuple(bakes.values()))

    def fields(self, table: dict[str, Any], where: str) -> dict[str, Any]:
        checked = {}
        for name, value in table.items():
            spec = JOB_FIELDS.get(name)
            if spec is None:
                raise self.fail(f"{where}: field {name!r}", f"unknown field{_suggestion(name, JOB_FIELDS)}")
            try:
                if name == "bake":
                    checked[name] = self.subtable(value, BAKE_FIELDS, where, name)
                elif name == "preview":
                    checked[name] = (
                        value if isinstance(value, bool) else self.subtable(value, PREVIEW_FIELDS, where, name)
                    )
                else:
                    checked[name] = spec.check(value)
            except _Bad as bad:
                raise self.fail(f"{where}: field {name!r}", str(bad)) from None
        return checked

    def subtable(self, value: Any, fields: dict[str, PlanField], where: str, name: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            kind = "true, false or a table" if name == "preview" else "a table"
            raise _Bad(f"must be {kind}, e.g. {name} = {{ {next(iter(fields))} = ... }}, got {_shown(value)}")
        checked = {}
        for key, item in value.items():
            spec = fields.get(key)
            if spec is None:
                raise self.fail(f"{where}: field '{name}.{key}'", f"unknown field{_suggestion(key, fields)}")
            try:
                checked[key] = spec.check(item)
            except _Bad as bad:
                raise self.fail(f"{where}: field '{name}.{key}'", str(bad)) from None
        return checked

    @staticmethod
    def merge(defaults: dict[str, Any], job: dict[str, Any]) -> dict[str, Any]:
        """The job's fields over the defaults'; the bake and preview tables merge key by key."""
        merged = {**defaults, **job}
        if "map" in job and "bake" not in job:
            merged.pop("bake", None)  # the defaults' bake options are for the jobs that bake
        if "map" in job and "shape" not in job:
            merged.pop("shape", None)
        if "shape" in job and "map" not in job:
            merged.pop("map", None)
        if isinstance(defaults.get("bake"), dict) and isinstance(job.get("bake"), dict):
            merged["bake"] = {**defaults["bake"], **job["bake"]}
        preview_default, preview_job = defaults.get("preview"), job.get("preview")
        if isinstance(preview_default, dict) and isinstance(preview_job, dict):
            merged["preview"] = {**preview_default, **preview_job}
        elif isinstance(preview_default, dict) and preview_job is True:
            merged["preview"] = preview_default  # "also preview", with the defaults' options
        return merged

    def jobs(self, number: int, where: str, fields: dict[str, Any]) -> list[Job]:
        if "input" not in fields:
            raise self.fail(f"{where}: field 'input'", 'missing: name the meshes, e.g. input = "meshes/*.glb"')
        if ("shape" in fields) == ("map" in fields):
            raise self.fail(f"{where}: field 'shape'", "give exactly one of shape (an image to bake) or map")
        if "depth" not in fields:
            raise self.fail(f"{where}: field 'depth'", "missing: the extrusion depth in scene units, e.g. depth = 0.02")
        if "bake" in fields and "map" in fields:
            raise self.fail(f"{where}: field 'bake'", "bake options go with shape, not with map")
        unwrap_fields = sorted({"resolution", "padding", "texels_per_unit", "time_limit"} & set(fields))
        if unwrap_fields and not fields.get("unwrap"):
            raise self.fail(f"{where}: field {unwrap_fields[0]!r}", "is an unwrap option: add unwrap = true")
        inputs = self.inputs(where, fields["input"])
        template = fields.get("output", DEFAULT_OUTPUT)
        if len(inputs) > 1 and "{stem}" not in template:  # ({dir} alone would give each folder one output)
            raise self.fail(f"{where}: field 'output'", f'matches {len(inputs)} meshes: it must contain "{{stem}}"')
        bake = self.bake_spec(where, fields) if "shape" in fields else None
        map_path = self.relative(where, "map", fields["map"]) if "map" in fields else None
        apply = _apply_arguments(fields)
        preview = self.preview_options(where, fields.get("preview", False))
        limits = tuple(
            sorted(
                (option.field, fields[name] * option.scale)
                for name, option in _LIMITS_BY_NAME.items()
                if name in fields
            )
        )
        return [
            Job(
                number=number,
                input=mesh,
                shown=self.shown(mesh),
                output=self.output(where, template, mesh),
                map=map_path,
                bake=bake,
                apply=apply,
                preview=preview,
                validate=fields.get("validate", False),
                limits=limits,
            )
            for mesh in inputs
        ]

    def inputs(self, where: str, patterns: tuple[str, ...]) -> list[Path]:
        found: dict[Path, None] = {}
        for pattern in patterns:
            if os.path.isabs(pattern):
                raise self.fail(f"{where}: field 'input'", f"{pattern!r} must be relative to the plan's folder")
            # A name that is a file is that file, brackets and all ("rock [lod0].obj"); the
            # pattern is matched inside the plan's folder, whose own name may hold brackets.
            if glob.has_magic(pattern) and not (self.folder / pattern).is_file():
                found_here = sorted(glob.glob(pattern, root_dir=self.folder, recursive=True))
                matches = [self.folder / p for p in found_here if (self.folder / p).is_file()]
                candidates = [p for p in matches if p.suffix.lower() in MESH_SUFFIXES]
                meshes = [p for p in candidates if not _inside(p, self.out)]  # never this batch's own outputs
                if not meshes:
                    what = (
                        "no file"
                        if not matches
                        else f"no mesh file ({', '.join(MESH_SUFFIXES)})"
                        if not candidates
                        else "only files inside the output folder, which a batch never reads"
                    )
                    raise self.fail(f"{where}: field 'input'", f"{pattern!r} matches {what}")
            else:  # a file that is missing now is that job's failure, reported while the others run
                mesh = self.relative(where, "input", pattern)
                if mesh.suffix.lower() not in MESH_SUFFIXES:
                    raise self.fail(
                        f"{where}: field 'input'", f"{pattern!r} is not a mesh ({', '.join(MESH_SUFFIXES)})"
                    )
                meshes = [mesh]
            found.update(dict.fromkeys(meshes))
        return list(found)

    def relative(self, where: str, name: str, relative: str) -> Path:
        if os.path.isabs(relative):
            raise self.fail(f"{where}: field {name!r}", f"{relative!r} must be relative to the plan's folder")
        return self.folder / relative

    def bake_spec(self, where: str, fields: dict[str, Any]) -> BakeSpec:
        shape = self.relative(where, "shape", fields["shape"])
        options = dict(fields.get("bake", {}))
        bits = int(options.pop("bits", 8))
        if "edt" in options:
            options["method"] = options.pop("edt")
        arguments = tuple(sorted(options.items()))
        from extrutool._version import __version__

        try:
            shape_digest = hashlib.sha256(shape.read_bytes()).hexdigest()
        except OSError:  # missing or unreadable: no bake, and each job that needs it fails saying so
            shape_digest = ""
        digest = hashlib.sha256(f"{shape_digest}{json.dumps([__version__, arguments, bits])}".encode())
        return BakeSpec(shape, arguments, bits, digest.hexdigest()[:32], shape_digest)

    def preview_options(self, where: str, value: bool | dict[str, Any]) -> tuple[tuple[str, Any], ...] | None:
        if value is False:
            return None
        options = {_RENDER_OPTION_NAMES.get(k, k): v for k, v in ({} if value is True else value).items()}
        from extrutool.render.options import RenderOptions

        try:
            RenderOptions(**options)  # the library's own checks of what the values mean
        except UsageError as error:
            raise self.fail(f"{where}: field 'preview'", error.message) from None
        return tuple(sorted(options.items()))

    def shown(self, mesh: Path) -> str:
        try:
            return mesh.relative_to(self.folder).as_posix()
        except ValueError:
            return mesh.as_posix()

    def output(self, where: str, template: str, mesh: Path) -> PurePosixPath:
        folder = PurePosixPath(self.shown(mesh)).parent.as_posix()
        name = template.replace("{stem}", mesh.stem).replace("{dir}", "" if folder == "." else folder)
        if any(c in name for c in "{}") or any(ord(c) < 32 for c in name):
            raise self.fail(
                f"{where}: field 'output'",
                f'{template!r}: the placeholders are "{{stem}}" (the input\'s name) and "{{dir}}" (its folder in the '
                "plan's), and control characters are not allowed",
            )
        if template.startswith("{dir}/") and folder == ".":
            name = name.removeprefix("/")  # an input at the top of the plan's folder
        relative = PurePosixPath(name)
        if relative.is_absolute() or ".." in relative.parts or not relative.name or "\\" in name:
            raise self.fail(f"{where}: field 'output'", f"{name!r} must be a relative path inside the output folder")
        if relative.parts[0] == CACHE_FOLDER:
            raise self.fail(f"{where}: field 'output'", f"{CACHE_FOLDER} is the batch's own folder")
        return relative

    def check_clashes(self, jobs: list[Job]) -> None:
        """Two jobs writing one file, or an output onto a file the batch reads (an input, a file
        an input references, a map, a shape), is an error. Names compare as a case-insensitive
        file system would compare them."""
        from extrutool.batch.digests import referenced_files

        seen: dict[str, Job] = {}
        for job in jobs:
            key = str(job.output).casefold()
            other = seen.setdefault(key, job)
            if other is not job:
                raise self.fail(
                    f"job {job.number}: field 'output'",
                    f"{job.label} and {other.label} would both write {job.output}.glb "
                    '(set output, e.g. output = "{stem}-bricks", or "{dir}/{stem}" for folders)',
                )
        read: dict[str, str] = {}
        for job in jobs:
            for path, what in (
                (job.input, "input"),
                *((p, f"input {job.shown} reads") for p in referenced_files(job.input)),
                (job.map, "map"),
                (job.bake.shape if job.bake else None, "shape"),
            ):
                if path is not None:
                    read.setdefault(_compared(path), f"{job.label}'s {what}")
        for job in jobs:
            for suffix in (".glb", ".png") if job.preview is not None else (".glb",):
                target = self.out / f"{job.output}{suffix}"
                if _compared(target) in read:
                    raise self.fail(
                        f"job {job.number}: field 'output'",
                        f"{job.output}{suffix} would overwrite a file the batch reads ({read[_compared(target)]})",
                    )


def _apply_arguments(fields: dict[str, Any]) -> tuple[tuple[str, Any], ...]:
    """The job's apply options as :func:`extrutool.apply` keyword arguments."""
    arguments: dict[str, Any] = {}
    for name in APPLY_FIELDS:
        if name not in fields or name in ("resolution", "padding", "texels_per_unit", "time_limit", "unwrap"):
            continue
        value = fields[name]
        if name == "material":
            arguments["materials"] = value
        elif name == "no_normal_map":
            arguments["normal_map"] = not value
        elif name == "color":
            arguments["base_color"] = (*value, 1.0)  # the field sets the colour, not its opacity
        else:
            arguments[name] = value
    if fields.get("unwrap"):
        names = {"resolution": "resolution", "padding": "padding", "texels_per_unit": "texels_per_unit"}
        unwrap = {field_name: fields[name] for name, field_name in names.items() if name in fields}
        if "time_limit" in fields:
            unwrap["time_limit_s"] = fields["time_limit"]
        arguments["unwrap"] = tuple(sorted(unwrap.items()))
    return tuple(sorted(arguments.items()))


def _compared(path: Path) -> str:
    return os.path.normcase(str(Path(os.path.abspath(path)).resolve())).casefold()


def _inside(path: Path, folder: Path) -> bool:
    try:
        path.resolve().relative_to(folder)
    except ValueError:
        return False
    return True


def _suggestion(name: str, known: Mapping[str, Any]) -> str:
    close = difflib.get_close_matches(name.replace("-", "_"), list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else f" (known: {', '.join(known)})"
