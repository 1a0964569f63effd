"""Fuzz targets (a reader, its seeds, a mutator and how deep its examples must get), the verdict
on one example, depth probes, and the seed that makes a run reproducible.

Verdicts. An example is **accepted**, or **refused** with an InputError or UsageError that hides
no bug; everything else is a **failure**: an InternalError (exit status 3), any other exception
(a traceback at the CLI), a refusal whose message or chained exception is one of
:data:`~extrutool.core.errors.NOT_INPUT_EXCEPTIONS` (an ImportError dressed up as "not a readable
mesh"), or an input a target's oracle says must be refused being accepted.

Depth. Each target names its reader's stages as functions; while an example runs, wrappers put
round them (and round the native decoders) note which of them were entered.
The figures say how far the fuzzing gets, and each target states the share of its examples that
must reach its key stage: a fuzzer that stops at the door fails its own test.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib
import os
import random
import shutil
import subprocess
import sys
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from extrutool.core.errors import NOT_INPUT_EXCEPTIONS, InputError, InternalError, UsageError

from ..formats import glb_table_problem
from . import mutators, seeds
from .seeds import Case

ROOT = Path(__file__).resolve().parents[2]
SAVED = ROOT / "tests" / "corpus" / "fuzz"
#: The campaign's corpus: inputs that reached code nothing before them did, replayed in CI.
CORPUS = SAVED / "corpus"


# --- verdicts ---------------------------------------------------------------------------------


#: Text by which a refusal's message shows it is really one of NOT_INPUT_EXCEPTIONS (Python's
#: own wording for a failed import, and those exception types' names). A fixed list: the
#: subclasses loaded vary with the machine and the import order, and the chain check below
#: catches the rest.
HIDDEN_BUG_MARKS = (
    "No module named",
    "cannot import name",
    "ModuleNotFoundError",
    *sorted(kind.__name__ for kind in NOT_INPUT_EXCEPTIONS),
)


@dataclass(frozen=True)
class Verdict:
    outcome: str  # "accepted", "refused" or "failure"
    detail: str = ""
    error: BaseException | None = field(default=None, compare=False)

    @property
    def failed(self) -> bool:
        return self.outcome == "failure"


def hidden_bug(error: BaseException) -> str | None:
    """What makes a refusal a bug in disguise: its message naming an exception no input can
    cause, or such an exception in its chain (``raise ... from None`` keeps ``__context__``)."""
    for mark in HIDDEN_BUG_MARKS:
        if mark in str(error):
            return f"refusal names {mark!r}"
    seen, link = set(), error.__cause__ or error.__context__
    while link is not None and id(link) not in seen:
        seen.add(id(link))
        if isinstance(link, NOT_INPUT_EXCEPTIONS):
            return f"refusal hides {type(link).__name__}: {link}"
        link = link.__cause__ or link.__context__
    return None


def verdict_of(reader: Callable[[Path], object], path: Path) -> Verdict:
    """Run ``reader`` on ``path`` and judge how it ended (warnings are verdicts too: ignored)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            reader(path)
    except InternalError as error:
        return Verdict("failure", f"InternalError: {error}", error)
    except (InputError, UsageError) as error:
        problem = hidden_bug(error)
        return Verdict("failure", f"{problem}: {error}", error) if problem else Verdict("refused", str(error), error)
    except Exception as error:  # a crash: at the CLI, a traceback
        return Verdict("failure", f"{type(error).__name__}: {error}", error)
    return Verdict("accepted")


# --- depth probes -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Stage:
    """A point in a reader that an example may get to: a Python function (its code object is
    watched) or a native one (``module.attribute``, wrapped while the fuzzing runs)."""

    label: str
    function: Callable | None = None
    native: tuple[str, str] | None = None


class Probe:
    """Notes which stages each example enters: while it watches, each stage's function is
    replaced, wherever extrutool's modules and classes hold it, by a wrapper that notes the
    stage and calls it (a trace function would see every call pygltflib makes, and cost five
    times the reading)."""

    def __init__(self, stages: tuple[Stage, ...]) -> None:
        self.stages = stages
        self.reached: set[str] = set()

    def _wrapper(self, original: Callable, label: str) -> Callable:
        @functools.wraps(original)
        def noted(*args, **kwargs):
            self.reached.add(label)
            return original(*args, **kwargs)

        return noted

    @contextlib.contextmanager
    def watching(self) -> Iterator[set[str]]:
        """Within the block, ``reached`` fills with the labels of the stages entered."""
        self.reached = set()
        by_function = {stage.function: stage.label for stage in self.stages if stage.function is not None}
        replaced: list[tuple[object, str, object]] = []
        holders: list[object] = []
        for name, module in list(sys.modules.items()):
            if name == "extrutool" or name.startswith("extrutool."):
                holders.append(module)
                holders.extend(value for value in vars(module).values() if isinstance(value, type))
        for holder in holders:
            for attribute, value in list(vars(holder).items()):
                label = by_function.get(value) if callable(value) else None
                if label is not None:
                    replaced.append((holder, attribute, value))
        for stage in self.stages:
            if stage.native is not None:
                module = importlib.import_module(stage.native[0])
                replaced.append((module, stage.native[1], getattr(module, stage.native[1])))
        labels = {**by_function}
        try:
            for holder, attribute, original in replaced:
                label = labels.get(original) or next(
                    s.label for s in self.stages if s.native == (holder.__name__, attribute)
                )
                setattr(holder, attribute, self._wrapper(original, label))
            yield self.reached
        finally:
            for holder, attribute, original in replaced:
                setattr(holder, attribute, original)


# --- targets ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Target:
    """What one fuzz target reads, from which seeds, mutated how, and how deep it must get:
    ``required`` is (stage label, least share of examples that enter it)."""

    name: str
    reader: Callable[[Path], object]
    seeds: Callable[[], tuple[Case, ...]]
    mutate: mutators.Mutator
    stages: tuple[Stage, ...]
    required: tuple[tuple[str, float], ...]
    #: An oracle independent of the reader: why this input must be refused, or None.
    must_refuse: Callable[[Case], str | None] | None = None

    @property
    def reader_name(self) -> str:
        return self.name.split("-")[0]


def _readers() -> dict[str, Callable[[Path], object]]:
    from extrutool.baking.extrusion_map import load_map
    from extrutool.core.images import read_image
    from extrutool.gltf.document import load_document
    from extrutool.gltf.mesh import load_mesh
    from extrutool.gltf.scene import load_scene

    return {"image": read_image, "map": load_map, "scene": load_scene, "document": load_document, "mesh": load_mesh}


def reader_for(folder_name: str) -> Callable[[Path], object]:
    """The reader of saved cases under ``tests/corpus/fuzz/<folder_name>/``: the name's part
    before its first dash (``scene-glb-json``: ``load_scene``)."""
    return _readers()[folder_name.split("-")[0]]


def _glb_table_oracle(case: Case) -> str | None:
    data = next(iter(case.values()))
    return glb_table_problem(data) if data[:4] == b"glTF" else None


def targets() -> dict[str, Target]:
    from extrutool.baking import extrusion_map
    from extrutool.core import images
    from extrutool.gltf import compression, document, extras, materials, mesh, mesh_files, reader, scene, schema

    read = _readers()
    decoded = Stage("pixels decoded", images.Image.__init__)
    header = Stage("image header checked", images.check_image_size)
    metadata = Stage("metadata parsers", extrusion_map.parse_max_distance)
    parsed = Stage("glTF parsed", schema.check_document_types)
    accessor = Stage("accessor decoding", reader.GltfReader.accessor)
    sparse = Stage("sparse accessor", reader.GltfReader._with_sparse)
    material = Stage("material read", materials.read_material)
    extrutool = Stage("extras.extrutool parsed", extras.material_from_extras)
    texture = Stage("texture decoded", reader.GltfReader._decode_texture)
    consolidated = Stage("document consolidated", document._consolidated)
    views = Stage("bufferView read", reader.GltfReader.view_bytes)
    draco = Stage("Draco layout checked", compression._draco_layout)
    draco_native = Stage("Draco decoder (native)", native=("DracoPy", "decode"))
    meshopt_view = Stage("meshopt layout checked", compression._meshopt_layout)
    meshopt_native = Stage("meshopt decoder (native)", native=("meshopt", "decode_gltf_buffer"))
    obj_read = Stage("trimesh parsed", mesh.checked_arrays)
    obj_mesh = Stage("mesh built", mesh._from_trimesh)
    obj_material = Stage("MTL material carried", mesh_files._obj_material)
    scene_built = Stage("scene built", scene.Primitive.__init__)
    gltf_stages = (parsed, accessor, sparse, material, extrutool, texture, scene_built)
    return {
        target.name: target
        for target in (
            Target(
                "image-png",
                read["image"],
                seeds.image_seeds,
                mutators.png_mutator(0.25),
                (header, decoded),
                (("image header checked", 0.5),),
            ),
            Target(
                "map-png",
                read["map"],
                seeds.map_seeds,
                mutators.png_mutator(0.7),
                (header, decoded, metadata),
                (("metadata parsers", 0.5),),
            ),
            Target(
                "scene-glb-json",
                read["scene"],
                seeds.gltf_seeds,
                mutators.gltf_json_mutator(),
                gltf_stages,
                (("accessor decoding", 0.5), ("extras.extrutool parsed", 0.3)),
            ),
            Target(
                "scene-gltf-json",
                read["scene"],
                seeds.gltf_text_seeds,
                mutators.gltf_json_mutator(),
                gltf_stages,
                (("accessor decoding", 0.5),),
            ),
            Target(
                "scene-glb-chunks",
                read["scene"],
                seeds.gltf_seeds,
                mutators.glb_table_mutator,
                (parsed, accessor, scene_built),
                (("glTF parsed", 0.25), ("accessor decoding", 0.2)),
                _glb_table_oracle,
            ),
            Target(
                "document-glb-json",
                read["document"],
                seeds.gltf_seeds,
                mutators.gltf_json_mutator(),
                (parsed, consolidated, views, accessor),
                (("document consolidated", 0.5),),
            ),
            Target(
                "scene-compressed",
                read["scene"],
                seeds.compressed_seeds,
                mutators.compressed_mutator,
                (parsed, draco, draco_native, meshopt_view, meshopt_native, accessor),
                # A third of the examples start from the Draco seed, two thirds from meshopt ones.
                (
                    ("Draco layout checked", 0.2),
                    ("Draco decoder (native)", 0.1),
                    ("meshopt layout checked", 0.4),
                    ("meshopt decoder (native)", 0.25),
                ),
            ),
            Target(
                "document-compressed",
                read["document"],
                seeds.compressed_seeds,
                mutators.compressed_mutator,
                (parsed, draco, draco_native, meshopt_view, meshopt_native),
                (("Draco layout checked", 0.15), ("meshopt layout checked", 0.4)),
            ),
            Target(
                "mesh-obj",
                read["mesh"],
                seeds.obj_seeds,
                mutators.obj_mutator,
                (obj_read, obj_mesh),
                (("trimesh parsed", 0.5),),
            ),
            Target(
                "document-obj",
                read["document"],
                seeds.obj_seeds,
                mutators.obj_mutator,
                (obj_read, obj_material),
                (("trimesh parsed", 0.5), ("MTL material carried", 0.2)),
            ),
        )
    }


# --- running ----------------------------------------------------------------------------------


def write_case(case: Case, folder: Path) -> Path:
    """The case's files in an empty ``folder``; the path of its first (the reader's input)."""
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    for name, data in case.items():
        (folder / name).write_bytes(data)
    return folder / next(iter(case))


@dataclass
class Result:
    verdict: Verdict
    reached: frozenset[str]


def run_case(target: Target, case: Case, folder: Path, probe: Probe | None = None) -> Result:
    path = write_case(case, folder)
    reached: set[str] = set()
    with probe.watching() if probe else contextlib.nullcontext(reached) as reached:
        verdict = verdict_of(target.reader, path)
    if not verdict.failed and verdict.outcome == "accepted" and target.must_refuse is not None:
        reason = target.must_refuse(case)
        if reason:
            verdict = Verdict("failure", f"accepted, yet {reason}")
    return Result(verdict, frozenset(reached))


def example_rng(seed: int, target: str, index: int) -> random.Random:
    return random.Random(f"{seed}/{target}/{index}")


def example(target: Target, seed: int, index: int) -> Case:
    """Example ``index`` of a run with ``seed``: the same case every time."""
    rng = example_rng(seed, target.name, index)
    starts = target.seeds()
    return target.mutate(starts[index % len(starts)], rng)


@dataclass
class Run:
    target: Target
    seed: int
    examples: int = 0
    outcomes: Counter = field(default_factory=Counter)
    reached: Counter = field(default_factory=Counter)
    failures: list[tuple[int, Case, Verdict]] = field(default_factory=list)

    def depth_lines(self) -> list[str]:
        return [
            f"{self.target.name}: {self.reached[stage.label]}/{self.examples} reached {stage.label}"
            for stage in self.target.stages
        ]

    def depth_problems(self) -> list[str]:
        """The required depths this run missed."""
        return [
            f"{self.target.name}: only {self.reached[label]}/{self.examples} examples reached {label} "
            f"(at least {share:.0%} must)"
            for label, share in self.target.required
            if self.reached[label] < share * self.examples
        ]


def fuzz(target: Target, seed: int, examples: int, folder: Path) -> Run:
    """``examples`` mutated seeds through the target's reader, with depth probes."""
    run = Run(target, seed)
    probe = Probe(target.stages)
    try:
        for index in range(examples):
            case = example(target, seed, index)
            result = run_case(target, case, folder / "case", probe)
            run.examples += 1
            run.outcomes[result.verdict.outcome] += 1
            run.reached.update(result.reached)
            if result.verdict.failed:
                run.failures.append((index, case, result.verdict))
    finally:  # broken files are not left for a test session's every-asset check
        shutil.rmtree(folder / "case", ignore_errors=True)
    return run


# --- saved cases ------------------------------------------------------------------------------


def case_digest(case: Case) -> str:
    digest = hashlib.sha256()
    for name, data in case.items():
        digest.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return digest.hexdigest()[:12]


def save_case(case: Case, folder: Path, prefix: str) -> Path:
    """A one-file case as ``<prefix>-<digest><suffix>``; one with files beside its input as a
    folder of them, ``<prefix>-<digest>/``."""
    folder.mkdir(parents=True, exist_ok=True)
    name = f"{prefix}-{case_digest(case)}"
    if len(case) == 1:
        (main,) = case
        path = folder / (name + Path(main).suffix)
        path.write_bytes(case[main])
        return path
    write_case(case, folder / name)
    return folder / name


def load_saved(path: Path) -> Case:
    """A saved case: a file (read as ``input<suffix>``) or a folder whose ``input.*`` file is the input."""
    if path.is_file():
        return {f"input{path.suffix}": path.read_bytes()}
    files = sorted(path.iterdir(), key=lambda p: (not p.name.startswith("input."), p.name))
    return {p.name: p.read_bytes() for p in files if p.is_file()}


def saved_cases(root: Path) -> list[Path]:
    """Every saved case under ``root``/<reader folder>/ (files, and folders holding an input.*)."""
    if not root.is_dir():
        return []
    found = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir() and p != CORPUS):
        for entry in sorted(folder.iterdir()):
            if entry.is_file() or any(entry.glob("input.*")):
                found.append(entry)
    return found


# --- the seed of a run ------------------------------------------------------------------------

#: The seed when neither the environment nor git gives one.
FIXED_SEED = 19


def run_seed() -> tuple[int, str]:
    """(seed, where it came from): EXTRUTOOL_FUZZ_SEED if set; else the git commit checked out,
    so each commit tries inputs no earlier one did and a failure is reproduced from the seed
    printed; else a fixed seed."""
    given = os.environ.get("EXTRUTOOL_FUZZ_SEED")
    if given:
        return int(given, 0), "EXTRUTOOL_FUZZ_SEED"
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        return int(head[:12], 16), f"git commit {head[:12]}"
    except (OSError, subprocess.SubprocessError, ValueError):
        return FIXED_SEED, "fixed (not a git checkout)"
