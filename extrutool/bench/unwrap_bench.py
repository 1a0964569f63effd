"""``extrutool bench unwrap``: what xatlas unwrapping costs, guarded in its child process.

Meshes of about 5,000 triangles (the issue's target size: an icosphere, a torus, a noisy rock
and a long cylinder) plus one of about 20,000, unwrapped end to end by
:func:`~extrutool.unwrap.unwrap.unwrap_document` (child process start-up included) at three atlas
resolutions, beside xatlas run in this process on the same mesh: the guard's price.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pygltflib
import trimesh

from extrutool.core.fileio import write_bytes_atomic
from extrutool.gltf.constants import ELEMENT_ARRAY_BUFFER
from extrutool.gltf.document import empty_document, load_document
from extrutool.unwrap.options import DEFAULT_PADDING, UnwrapOptions
from extrutool.unwrap.unwrap import unwrap_document
from extrutool.unwrap.xatlas_worker import parametrize

TARGET_S = 1.0  # a 5,000-triangle mesh, end to end


def _meshes(quick: bool) -> dict[str, trimesh.Trimesh]:
    rng = np.random.default_rng(5)
    rock = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    rock.vertices *= 1.0 + 0.15 * rng.standard_normal((len(rock.vertices), 1))
    meshes = {
        "icosphere": trimesh.creation.icosphere(subdivisions=4),
        "torus": trimesh.creation.torus(major_radius=1.0, minor_radius=0.3, major_sections=64, minor_sections=40),
        "rock": rock,
        "cylinder": trimesh.creation.cylinder(radius=0.3, height=4.0, sections=1250),
    }
    if not quick:
        meshes["icosphere-20k"] = trimesh.creation.icosphere(subdivisions=5)
    return meshes


def _write(mesh: trimesh.Trimesh, path: Path) -> Path:
    document = empty_document(path)
    attributes = pygltflib.Attributes(
        POSITION=document.add_accessor(np.asarray(mesh.vertices, np.float32), bounds=True)
    )
    indices = document.add_accessor(np.asarray(mesh.faces, np.uint32).reshape(-1), target=ELEMENT_ARRAY_BUFFER)
    document.gltf.meshes.append(
        pygltflib.Mesh(primitives=[pygltflib.Primitive(attributes=attributes, indices=indices)])
    )
    document.gltf.nodes.append(pygltflib.Node(mesh=0))
    document.gltf.scenes[0].nodes.append(0)
    document.save(path)
    return path


def _in_process_s(mesh: trimesh.Trimesh, resolution: int) -> float:
    """xatlas on ``mesh`` in this process, with the options the guarded unwrap gives its child."""
    options = {"resolution": resolution, "padding": DEFAULT_PADDING, "texels_per_unit": 0.0}
    started = time.perf_counter()
    parametrize(np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.uint32), options)
    return time.perf_counter() - started


def run(out_dir: str | os.PathLike[str] = "docs", *, quick: bool = False, log: Callable[[str], None] = print) -> Path:
    """Time unwrapping and write ``bench-unwrap.md`` and ``bench-unwrap.json`` into ``out_dir``."""
    started = time.perf_counter()
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    resolutions = (1024,) if quick else (512, 1024, 2048)
    repeats = 1 if quick else 3
    rows = []
    with tempfile.TemporaryDirectory(prefix="extrutool-bench-") as scratch:
        for name, mesh in _meshes(quick).items():
            path = _write(mesh, Path(scratch) / f"{name}.glb")
            for resolution in resolutions:
                times, report = [], None
                for _ in range(repeats):
                    document = load_document(path)
                    begun = time.perf_counter()
                    (report,) = unwrap_document(document, UnwrapOptions(resolution=resolution))
                    times.append(time.perf_counter() - begun)
                inside = statistics.median(_in_process_s(mesh, resolution) for _ in range(repeats))
                rows.append(
                    {
                        "mesh": name,
                        "triangles": len(mesh.faces),
                        "resolution": resolution,
                        "seconds": statistics.median(times),
                        "in_process_seconds": inside,
                        "charts": report.charts,
                        "utilization": report.utilization,
                        "vertices_after": report.vertices_after,
                    }
                )
                log(f"bench unwrap: {name} {len(mesh.faces)} triangles at {resolution}: {rows[-1]['seconds']:.2f} s")
    small = [r for r in rows if r["triangles"] <= 6000 and r["resolution"] == 1024]
    worst = max(r["seconds"] for r in small)
    lines = [
        "# Unwrap benchmark",
        "",
        "Written by `extrutool bench unwrap" + (" --quick" if quick else "") + "`; rerun it to refresh. "
        f"{os.cpu_count()} cores, Python {platform.python_version()}; medians of {repeats} runs; "
        f"total {time.perf_counter() - started:.0f} s.",
        "",
        "## Target",
        "",
        f"- Unwrap of a 5,000-triangle mesh in at most {TARGET_S:g} s (end to end, guard included, atlas 1024): "
        f"**{'met' if worst <= TARGET_S else 'missed'}**, slowest {worst:.2f} s.",
        "",
        "## Time and atlas quality",
        "",
        "| mesh | triangles | atlas | guarded unwrap s | xatlas in-process s | guard's share | charts | utilization "
        "| vertices after |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in rows:
        share = 1.0 - r["in_process_seconds"] / r["seconds"]
        lines.append(
            f"| {r['mesh']} | {r['triangles']} | {r['resolution']} | {r['seconds']:.3f} | "
            f"{r['in_process_seconds']:.3f} | {share:.0%} | {r['charts']} | {r['utilization']:.2f} | "
            f"{r['vertices_after']} |"
        )
    lines += [
        "",
        "The guarded unwrap runs xatlas in a child process (a hang or crash stops there, not in the CLI):",
        "its price is the child's start-up and the mesh's round trip, the difference between the two times.",
        "A larger atlas costs packing time and buys finer chart placement (utilization is the share of the",
        "atlas the charts cover).",
        "",
    ]
    report_path = folder / "bench-unwrap.md"
    write_bytes_atomic(report_path, "\n".join(lines).encode("utf-8"))
    write_bytes_atomic(folder / "bench-unwrap.json", json.dumps({"rows": rows}, indent=1).encode("utf-8"))
    return report_path


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else "docs", quick="--quick" in sys.argv)
