"""UV unwrapping with xatlas: charts and packing per triangle primitive, every attribute split.

xatlas runs in a child process with a time limit (``xatlas_worker.py``), so a pathological
mesh can neither hang nor crash the caller. xatlas cuts seams, so vertices are split: every
per-vertex attribute (and morph target) of the primitive is copied through the returned vertex
mapping, and the atlas becomes a new UV set (or replaces TEXCOORD_0 on request). Nodes,
materials and everything else in the document stay as they were.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
import time
import warnings
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pygltflib

from extrutool.core.errors import ExtrutoolWarning, InputError
from extrutool.gltf.constants import ELEMENT_ARRAY_BUFFER
from extrutool.gltf.document import Document, attribute_names, primitive_indices, triangle_primitives
from extrutool.gltf.prune import prune
from extrutool.unwrap.options import UnwrapOptions

_WORKER = Path(__file__).with_name("xatlas_worker.py")


@dataclass(frozen=True, kw_only=True)
class UnwrappedPrimitive:
    """What unwrapping did to one primitive."""

    name: str
    triangles: int
    vertices_before: int
    vertices_after: int
    charts: int
    uv_set: str
    dropped_triangles: int
    seconds: float
    utilization: float = 0.0  # share of the atlas the charts cover


def _run_xatlas(
    positions: np.ndarray, faces: np.ndarray, options: UnwrapOptions, seconds: float, name: str, origin: Path
):
    request = io.BytesIO()
    settings = {
        "resolution": options.resolution,
        "padding": options.padding,
        "texels_per_unit": options.texels_per_unit,
    }
    np.savez(request, positions=positions, faces=faces, options=json.dumps(settings))
    try:
        done = subprocess.run(
            [sys.executable, "-I", str(_WORKER)],
            input=request.getvalue(),
            capture_output=True,
            timeout=seconds,
            check=False,
        )
    except subprocess.TimeoutExpired:
        raise InputError(
            f"primitive {name}: xatlas did not finish within {options.time_limit_s:g} s (stopped); "
            "simplify the mesh or raise --time-limit",
            origin,
        ) from None
    if done.returncode != 0:
        detail = done.stderr.decode("utf-8", "replace").strip().splitlines()
        why = f"signal {-done.returncode}" if done.returncode < 0 else (detail[-1][:200] if detail else "no message")
        advice = (
            "; the mesh may be too large or too broken for xatlas: simplify or split it"
            if why.startswith("signal")
            else ""
        )
        raise InputError(f"primitive {name}: xatlas failed ({why}){advice}", origin)
    try:
        result = np.load(io.BytesIO(done.stdout))
        return {key: result[key] for key in ("vmapping", "indices", "uvs", "charts", "utilization")}
    except (ValueError, KeyError, OSError, EOFError):
        raise InputError(f"primitive {name}: xatlas's worker answered something unreadable", origin) from None


def _clean_triangles(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Which triangles have three distinct corners and an area xatlas can chart."""
    distinct = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    corners = positions[faces].astype(np.float64)
    area2 = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    extent = float(np.ptp(positions, axis=0).max()) if len(positions) else 0.0
    return distinct & (area2 > (extent * 1e-7) ** 2)


def _free_uv_set(primitive: pygltflib.Primitive) -> int:
    """The lowest TEXCOORD set the primitive lacks (sets must be numbered without gaps)."""
    used = {int(name.split("_")[1]) for name in attribute_names(primitive) if name.startswith("TEXCOORD_")}
    return next(k for k in range(len(used) + 1) if k not in used)


def unwrap_document(
    document: Document,
    options: UnwrapOptions | None = None,
    only: Collection[tuple[int, int]] | None = None,
) -> list[UnwrappedPrimitive]:
    """Unwrap the triangle primitives of ``document`` in place: every one, or with ``only`` those
    whose (mesh index, primitive index) it holds (``apply --unwrap --material`` unwraps only
    the targeted ones; the others keep their attributes as they are). Returns what was done."""
    options = options or UnwrapOptions()
    gltf = document.gltf
    done: list[UnwrappedPrimitive] = []
    replaced: set[int] = set()
    primitives = triangle_primitives(document)
    if not primitives:
        raise InputError("mesh has no triangles to unwrap", document.origin)
    if only is not None:
        primitives = [(mesh, number, primitive) for mesh, number, primitive in primitives if (mesh, number) in only]
    deadline = time.perf_counter() + options.time_limit_s  # one budget for the whole document
    for mesh_index, number, primitive in primitives:
        started = time.perf_counter()
        target_set = 0 if options.replace else _free_uv_set(primitive)
        name = f"{gltf.meshes[mesh_index].name or mesh_index}/{number}"
        if primitive.attributes.POSITION is None:
            raise InputError(f"primitive {name} has no POSITION", document.origin)
        positions = document.read(primitive.attributes.POSITION, ("VEC3",)).astype(np.float32)
        if not np.isfinite(positions).all():
            raise InputError(f"primitive {name} has NaN or infinite positions", document.origin)
        faces = primitive_indices(document, primitive, name)
        keep = _clean_triangles(positions, faces)
        if not keep.any():
            raise InputError(f"primitive {name} has only degenerate (zero-area) triangles", document.origin)
        if not keep.all():
            warnings.warn(
                f"{document.origin}: primitive {name}: dropped {int((~keep).sum())} degenerate triangle(s)",
                ExtrutoolWarning,
                stacklevel=2,
            )
        remaining = deadline - time.perf_counter()
        if remaining <= 0:
            raise InputError(
                f"primitive {name}: the time limit of {options.time_limit_s:g} s ran out before it "
                "(the limit covers the whole mesh); raise --time-limit",
                document.origin,
            )
        result = _run_xatlas(positions, faces[keep].astype(np.uint32), options, remaining, name, document.origin)
        vmapping, indices, uvs = result["vmapping"], result["indices"], result["uvs"]
        if not np.isfinite(uvs).all() or (len(vmapping) and vmapping.max() >= len(positions)):
            raise InputError(f"primitive {name}: xatlas returned an unusable atlas", document.origin)
        for attribute in attribute_names(primitive):
            old = getattr(primitive.attributes, attribute)
            replaced.add(old)
            if attribute == f"TEXCOORD_{target_set}":
                continue  # --replace-uvs: the atlas takes its place below
            setattr(primitive.attributes, attribute, _split(document, old, vmapping, bounds=attribute == "POSITION"))
        for target in primitive.targets or []:
            for key, old in list(target.items()):
                replaced.add(old)
                target[key] = _split(document, old, vmapping, bounds=True)
        setattr(primitive.attributes, f"TEXCOORD_{target_set}", document.add_accessor(uvs.astype(np.float32)))
        if primitive.indices is not None:
            replaced.add(primitive.indices)
        index_type = np.uint16 if len(vmapping) < 65536 else np.uint32
        primitive.indices = document.add_accessor(indices.reshape(-1).astype(index_type), target=ELEMENT_ARRAY_BUFFER)
        done.append(
            UnwrappedPrimitive(
                name=name,
                triangles=int(keep.sum()),
                vertices_before=len(positions),
                vertices_after=len(vmapping),
                charts=int(result["charts"]),
                uv_set=f"TEXCOORD_{target_set}",
                dropped_triangles=int((~keep).sum()),
                seconds=time.perf_counter() - started,
                utilization=float(result.get("utilization", 0.0)),
            )
        )
    prune(document, replaced)
    return done


def _split(document: Document, accessor: int, vmapping: np.ndarray, *, bounds: bool) -> int:
    """A new accessor holding ``accessor``'s values for each new vertex."""
    info = document.gltf.accessors[accessor]
    values = document.read(accessor)
    if len(values) <= int(vmapping.max(initial=0)):
        raise InputError(f"accessor {accessor} has fewer values than the primitive's vertices", document.origin)
    width = values.shape[1]
    copied = values[vmapping] if width > 1 else values[vmapping, 0]
    return document.add_accessor(
        copied, normalized=bool(info.normalized), bounds=bounds or info.min is not None, kind=info.type
    )
