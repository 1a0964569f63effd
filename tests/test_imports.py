"""What each entry point loads: ``import extrutool`` none of the heavy libraries, each step only
what it runs (numba and OpenCV for a bake, never for ``validate``).

Each check runs in a fresh interpreter (this one has loaded everything already) and reads its
``sys.modules`` afterwards, so they stay cheap: no step here bakes more than a 16 x 16 mask.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import extrutool
from extrutool.demo import builtin

#: The libraries that cost a command a noticeable start-up (numba alone is about 0.4 s).
HEAVY = ("numba", "cv2", "OpenImageIO", "trimesh", "moderngl", "DracoPy", "meshopt")


def loaded_after(code: str, *args: str, watch: tuple[str, ...] = HEAVY) -> set[str]:
    """The ``watch`` top-level modules a fresh interpreter holds after running ``code``."""
    probe = textwrap.dedent(code) + textwrap.dedent(
        f"""
        import json as _json, sys as _sys
        print(_json.dumps(sorted({{name.split(".")[0] for name in _sys.modules}} & {set(watch)!r})))
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", probe, *args], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    return set(json.loads(done.stdout.splitlines()[-1]))


def test_importing_the_package_loads_no_heavy_library():
    assert loaded_after("import extrutool") == set()


def test_naming_the_api_loads_no_heavy_library():
    # Resolving a name imports its module, not the libraries its functions call.
    names = ["Camera", "ExtrusionMap", "ExtrusionMaterial", "SurfaceMesh", "Document", "Scene", "bake", "apply"]
    names += ["validate", "load_map", "load_mesh", "load_document", "load_scene", "shape_mask", "MapAtlas"]
    code = f"import extrutool\nfor name in {names!r}:\n    getattr(extrutool, name)\n"
    assert loaded_after(code) == set()


def test_the_defaults_commands_read_load_no_heavy_library():
    # A command's --help shows these defaults: reading them must not start numba or OpenCV.
    code = """
    from extrutool.baking.bake import DEFAULT_MAX_DISTANCE
    from extrutool.core.images import MAX_IMAGE_SIDE
    from extrutool.gltf.extras import DEFAULT_MAX_STEPS
    import extrutool.gltf.attach, extrutool.gltf.validate
    """
    assert loaded_after(code) == set()


def test_the_validate_module_starts_node_before_loading_numpy():
    # validate() spawns node, then imports its asset readers while node runs: importing the module
    # must not already pay for them.
    assert loaded_after("import extrutool.gltf.validate", watch=(*HEAVY, "numpy", "pygltflib")) == set()


@pytest.fixture(scope="module")
def small_asset(tmp_path_factory):
    mask = np.zeros((16, 16), bool)
    mask[4:12, 4:12] = True
    path = tmp_path_factory.mktemp("imports") / "small.glb"
    extrutool.save_asset(extrutool.apply(builtin.quad(), extrutool.bake(mask), depth=0.05), path)
    return path


def test_validate_loads_no_numba(small_asset, gltf_validator):
    code = """
    import sys, extrutool
    report = extrutool.validate(sys.argv[1])
    assert report.ok and report.extrusion_materials == 1, report
    """
    # It decodes the map (OpenImageIO) to check it; nothing that bakes, renders or reads meshes.
    assert loaded_after(code, str(small_asset)) == {"OpenImageIO"}


def test_bake_loads_numba_and_opencv():
    # The other side of the checks above: a step that runs the kernels does load them here.
    code = """
    import numpy as np, extrutool
    mask = np.zeros((16, 16), bool)
    mask[4:12, 4:12] = True
    extrutool.bake(mask)
    """
    assert loaded_after(code) == {"numba", "cv2"}
