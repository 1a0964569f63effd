"""The warm Khronos validator: one node process (``gltf_validator.cjs --serve``) asked about many
assets, giving the same reports as a node started per asset, and surviving what kills or hangs it."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest

from extrutool.core.errors import InputError
from extrutool.core.limits import limits_in_effect
from extrutool.gltf.validate import WarmValidator, khronos_reports, shared_validator, validate

from .conftest import deliberately_invalid
from .glb import read_glb, write_glb
from .procedural import cylinder, icosphere, shared_box

QUAD = Path(__file__).parent / "corpus" / "good" / "quad.glb"


@pytest.fixture
def warm(gltf_validator):
    with WarmValidator() as validator:
        yield validator


def _broken_accessor(path: Path) -> Path:
    """The good quad with its positions claiming 100 times the vertices their bufferView holds."""
    document, blob = read_glb(QUAD)
    document["accessors"][0]["count"] = 400
    return deliberately_invalid(write_glb(path, document, blob))


def _quad_gltf(folder: Path, buffer_uri: str) -> Path:
    """The good quad as a .gltf in ``folder`` whose buffer is the file ``buffer_uri`` names."""
    document, blob = read_glb(QUAD)
    document["buffers"][0]["uri"] = buffer_uri
    folder.mkdir(parents=True, exist_ok=True)
    (folder / buffer_uri).resolve().parent.mkdir(parents=True, exist_ok=True)
    (folder / buffer_uri).resolve().write_bytes(blob)
    path = folder / "quad.gltf"
    path.write_text(json.dumps(document))
    return path


def test_warm_and_cold_reports_are_the_same(warm, tmp_path):
    broken = _broken_accessor(tmp_path / "broken.glb")
    for path in (QUAD, broken):
        assert validate(path, validator=warm) == validate(path)
    valid, invalid = validate(QUAD, validator=warm), validate(broken, validator=warm)
    assert valid.ok and valid.extrusion_materials == 1
    # The validator's own finding, and extrutool's reading of the same broken accessor.
    assert invalid.errors > 0 and any(m["code"] == "ACCESSOR_TOO_LONG" for m in invalid.messages), invalid.messages
    assert invalid.schema_problem is not None


def test_many_assets_go_through_one_node_process(warm, tmp_path):
    files = [
        QUAD,
        shared_box(tmp_path / "box.glb"),
        cylinder(tmp_path / "cylinder.glb"),
        icosphere(tmp_path / "ico.glb"),
    ]
    pid = warm.start()
    warm_issues = [warm.report(path)["issues"] for path in files * 2]
    assert warm.pid == pid
    cold_issues = [report["issues"] for report in khronos_reports(files)]
    assert warm_issues == cold_issues * 2
    assert len({json.dumps(issues, sort_keys=True) for issues in cold_issues}) > 1  # the assets differ


def test_a_file_node_cannot_read_is_an_input_error_and_node_goes_on(warm, tmp_path):
    pid = warm.start()
    garbage = tmp_path / "garbage.bin"
    garbage.write_bytes(b"not a glTF at all")
    with pytest.raises(InputError, match="could not detect glTF format") as refused:
        warm.report(garbage)
    assert refused.value.path == str(garbage)
    gone = tmp_path / "gone.glb"  # checked by Python, then deleted before node opens it
    with pytest.raises(InputError, match="no such file") as missing, warm.asking(gone) as answer:
        answer()
    assert missing.value.path == str(gone)
    assert warm.report(QUAD)["issues"]["numErrors"] == 0
    assert warm.pid == pid  # the refusals were answers: node did not die


def test_a_node_killed_between_requests_is_restarted(warm):
    expected = validate(QUAD, validator=warm)
    first = warm.pid
    os.kill(first, signal.SIGKILL)
    assert validate(QUAD, validator=warm) == expected
    assert warm.pid not in (None, first)


def test_a_request_that_hangs_times_out_and_the_validator_recovers(warm, tmp_path):
    first = warm.start()
    fifo = tmp_path / "hangs.glb"
    os.mkfifo(fifo)  # node blocks opening it: no writer ever comes (readable_file refuses it first)
    warm.timeout_s = 0.5
    with pytest.raises(InputError, match=r"did not finish within 0\.5 s") as hung, warm.asking(fifo) as answer:
        answer()
    assert hung.value.path == str(fifo)
    assert warm.pid is None
    warm.timeout_s = 120.0
    assert warm.report(QUAD)["issues"]["numErrors"] == 0
    assert warm.pid not in (None, first)


def test_server_mode_keeps_resources_inside_the_asset_folder(warm, tmp_path):
    inside = _quad_gltf(tmp_path / "inside", "quad.bin")
    outside = _quad_gltf(tmp_path / "asset", "../elsewhere/quad.bin")  # a valid buffer, one folder up
    assert not [m for m in warm.report(inside)["issues"]["messages"] if m["code"] == "IO_ERROR"]
    report = warm.report(outside)
    refused = [m for m in report["issues"]["messages"] if m["code"] == "IO_ERROR"]
    assert refused and all("points outside the asset's folder" in m["message"] for m in refused), refused
    assert report["issues"] == khronos_reports([outside])[0]["issues"]


def test_the_limit_in_effect_applies_to_each_request(warm, tmp_path):
    asset = _quad_gltf(tmp_path, "quad.bin")
    assert asset.stat().st_size < 8192 < (tmp_path / "quad.bin").stat().st_size
    pid = warm.start()  # started under the default limit

    def io_errors() -> list[str]:
        return [m["message"] for m in warm.report(asset)["issues"]["messages"] if m["code"] == "IO_ERROR"]

    assert io_errors() == []
    with limits_in_effect(file_bytes=8192):
        said = io_errors()
        assert said and all("larger than the limit" in message for message in said), said
    assert io_errors() == []
    assert warm.pid == pid


def test_closed_validators_and_the_shared_one(gltf_validator):
    with WarmValidator() as validator:
        pid = validator.start()
    assert validator.pid is None
    with pytest.raises(OSError):
        os.kill(pid, 0)  # node is gone (reaped), not left running
    with pytest.raises(ValueError, match="closed"):
        validator.report(QUAD)
    shared = shared_validator()
    assert shared_validator() is shared
    assert validate(QUAD, validator=shared).ok


def test_a_forked_child_starts_its_own_node_and_leaves_its_parents_alone(gltf_validator):
    shared = shared_validator()
    parent_node = shared.start()
    child = os.fork()
    if child == 0:  # the child: exits with what it found, never returning into pytest
        status = 1
        try:
            own = shared_validator()
            ok = own is not shared and own.start() != parent_node and own.report(QUAD)["issues"]["numErrors"] == 0
            own.close()
            status = 0 if ok else 1
        finally:
            os._exit(status)
    _, status = os.waitpid(child, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    assert shared.report(QUAD)["issues"]["numErrors"] == 0 and shared.pid == parent_node
