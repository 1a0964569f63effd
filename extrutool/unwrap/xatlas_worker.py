"""Runs xatlas on one mesh in a child process (``extrutool.unwrap.unwrap`` starts it by file path).

Kept free of extrutool imports, so the child starts in a fraction of a second, and a crash or
a hang in xatlas ends this process, never the CLI. Reads an ``.npz`` on stdin (positions,
faces, options), writes an ``.npz`` on stdout (vmapping, indices, uvs, width, height, charts,
utilization).
"""

import io
import json
import sys

import numpy as np
import xatlas


def parametrize(positions: np.ndarray, faces: np.ndarray, options: dict) -> dict[str, np.ndarray]:
    """xatlas's charts and packing of one mesh, with ``options`` (resolution, padding,
    texels_per_unit): the vertex mapping, new indices, UVs and the atlas's figures."""
    chart_options = xatlas.ChartOptions()
    pack_options = xatlas.PackOptions()
    pack_options.resolution = int(options["resolution"])
    pack_options.padding = int(options["padding"])
    pack_options.texels_per_unit = float(options["texels_per_unit"])
    pack_options.bilinear = True
    atlas = xatlas.Atlas()
    atlas.add_mesh(positions, faces)
    atlas.generate(chart_options, pack_options)
    vmapping, indices, uvs = atlas[0]
    return {
        "vmapping": np.asarray(vmapping, np.int64),
        "indices": np.asarray(indices, np.int64),
        "uvs": np.asarray(uvs, np.float32),
        "width": np.int64(atlas.width),
        "height": np.int64(atlas.height),
        "charts": np.int64(atlas.chart_count),
        "utilization": np.float64(np.mean(atlas.utilization)) if atlas.atlas_count else np.float64(0.0),
    }


def main() -> None:
    request = np.load(io.BytesIO(sys.stdin.buffer.read()))
    result = parametrize(request["positions"], request["faces"], json.loads(str(request["options"])))
    out = io.BytesIO()
    np.savez(out, **result)
    sys.stdout.buffer.write(out.getvalue())


if __name__ == "__main__":
    main()
