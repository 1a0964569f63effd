"""Untrusted assets (tests/corpus/hostile/, made by tests/corpus/make_corpus.py): URIs that
climb out of the asset's folder, absolute paths, a symbolic link out, file: and network schemes,
images that declare gigapixels, accessors and chunks whose lengths lie, a billion triangles.

Every reader refuses each with exit status 1 and one line naming the file. No network request is
made (sockets are disarmed while the commands run), and the memory-hungry lies are run in a child
process under a 1 GiB address-space limit whose peak resident memory must stay small.
"""

from __future__ import annotations

import base64
import json
import os
import resource
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from extrutool.commands.main import main
from extrutool.core.images import write_image

from .conftest import deliberately_invalid
from .corpus import make_corpus

CORPUS = Path(__file__).parent / "corpus"
HOSTILE, GOOD = CORPUS / "hostile", CORPUS / "good"
ADDRESS_SPACE = 1 << 30  # the child's limit: what a refused input may at most make us reserve
PEAK_RSS_MB = 600  # a preview of a small asset peaks near 250 MB (interpreter, numba, Mesa)

#: OpenImageIO refuses the largest declared images itself (its words vary with its version), and
#: extrutool's own limit refuses what OpenImageIO would decode.
TOO_LARGE = ("exceeds the", "over the limit", "header claims a")
# (file, what the one line must say, or a tuple of alternatives)
REFUSED = {
    "buffer-traversal.gltf": "points outside the asset's folder",
    "buffer-deep-traversal.gltf": "points outside the asset's folder",
    "buffer-encoded-traversal.gltf": "points outside the asset's folder",
    "buffer-absolute.gltf": "points outside the asset's folder",
    "buffer-unc.gltf": "points outside the asset's folder",
    "buffer-drive.gltf": "is not a relative file path; refusing to fetch it",
    "buffer-file-scheme.gltf": "is not a relative file path; refusing to fetch it",
    "buffer-http.gltf": "is not a relative file path; refusing to fetch it",
    "buffer-https.gltf": "is not a relative file path; refusing to fetch it",
    "image-ftp.gltf": "is not a relative file path; refusing to fetch it",
    "image-traversal.gltf": "points outside the asset's folder",
    "image-symlink-escape.gltf": "points outside the asset's folder",
    "huge-map-image.glb": TOO_LARGE,
    "huge-map-jpeg.glb": "claims a 3433 MB image",
    "billion-triangles.glb": "declares 1,000,000,000 triangles, over the limit",
    "lying-accessor-count.glb": "needs 12000000000 bytes but its bufferView holds 48",
    "view-past-buffer.glb": "bufferView 0 runs past the end of buffer 0",
    "lying-chunk-length.glb": "GLB 'JSON' chunk of",  # its length, four times the file's, is the corpus's
    "zeros-position.glb": "has neither a bufferView nor sparse values",
    "zeros-with-sparse.glb": "of zeros with no bufferView, over the limit",
    "sparse-without-values.glb": "sparse needs both indices and values",
    "tiny-stride.glb": "byteStride 1 is smaller than its 12-byte elements",
    "many-views.glb": "more than 4x their buffers'",
    "buffer-nul.gltf": "holds a NUL character",
    "buffer-long-uri.gltf": "cannot be resolved to a file beside the asset",
    "many-nodes.gltf": "more than 100,000 JSON objects and arrays",
    "texture-bomb.obj": "texture 'texture-bomb.png': image is 16000x11000",
}
IMAGES = {
    "huge-declared.jpg": "claims a 3433 MB image",
    "huge-declared.tif": "claims a 9536 MB image",
    "huge-declared.exr": TOO_LARGE,
    "texture-bomb.png": "over the limit of 67,108,864",
}
#: What is only read by some commands: the material file beside an OBJ; views that only
#: commands rewriting the asset copy (a preview reads them in place).
NOT_AN_INPUT = {"texture-bomb.mtl"}
ONLY = {"many-views.glb": ("apply", "unwrap"), "texture-bomb.obj": ("apply", "unwrap")}
#: Lies about sizes: run where memory is limited and measured.
MEMORY = [
    "billion-triangles.glb",
    "lying-accessor-count.glb",
    "huge-map-image.glb",
    "huge-map-jpeg.glb",
    "lying-chunk-length.glb",
    "huge-declared.jpg",
    "huge-declared.tif",
    "huge-declared.exr",
    "zeros-position.glb",
    "zeros-with-sparse.glb",
    "tiny-stride.glb",
    "many-views.glb",
    "many-nodes.gltf",
    "texture-bomb.obj",
    "texture-bomb.png",
]


def _commands(name: str, out: Path) -> list[list[str]]:
    path = str(HOSTILE / name)
    if name in IMAGES:
        commands = [
            ["bake", path, "-o", str(out / "m.png")],
            ["apply", str(GOOD / "quad.obj"), "-m", path, "-o", str(out / "a.glb"), "--depth", "0.05"],
        ]
    else:
        commands = [
            ["preview", path, "-o", str(out / "p.png"), "--size", "32x32"],
            ["apply", path, "-m", str(GOOD / "map.png"), "-o", str(out / "a.glb"), "--depth", "0.05"],
            ["unwrap", path, "-o", str(out / "u.glb")],
        ]
    return [argv for argv in commands if argv[0] in ONLY.get(name, (argv[0],))]


@pytest.fixture
def no_network(monkeypatch):
    """Any attempt to resolve or connect fails the test."""

    def refuse(*args, **kwargs):
        raise AssertionError(f"a network call was made: {args!r}")

    monkeypatch.setattr(socket, "getaddrinfo", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    monkeypatch.setattr(socket.socket, "connect", refuse)


def test_the_hostile_corpus_is_what_the_generator_makes():
    files = make_corpus.hostile_inputs(make_corpus.good_inputs())
    assert {p.name for p in HOSTILE.iterdir()} == set(files) | set(make_corpus.HOSTILE_LINKS)
    assert set(REFUSED) | set(IMAGES) | NOT_AN_INPUT == set(files)
    for link, target in make_corpus.HOSTILE_LINKS.items():
        assert (HOSTILE / link).is_symlink() and os.readlink(HOSTILE / link) == target


@pytest.mark.parametrize("name", sorted({**REFUSED, **IMAGES}))
def test_every_reader_refuses_the_hostile_file(gl, tmp_path, capfd, no_network, name):
    message = {**REFUSED, **IMAGES}[name]
    for argv in _commands(name, tmp_path):
        code = main(argv)
        err = capfd.readouterr().err
        lines = err.strip().splitlines()
        assert code == 1 and len(lines) == 1, (argv[0], err)
        expected = (message,) if isinstance(message, str) else message
        assert lines[0].startswith(f"extrutool: error: {HOSTILE / name}"), (argv[0], lines)
        assert any(m in lines[0] for m in expected), (argv[0], lines)
        assert not list(tmp_path.iterdir()), f"{argv[0]} left a file behind"


# Runs extrutool under the address-space limit and reports its peak memory. It is started as a
# small process of its own, which then forks extrutool: a child forked straight from pytest
# counts pytest's own resident pages in its peak (Linux keeps the peak of the memory a child was
# forked with across exec), so the figure would grow with whatever earlier tests left in memory.
_LIMITED = """
import os, resource, subprocess, sys
limit = int(sys.argv[1])
child = subprocess.Popen(
    [sys.executable, "-m", "extrutool", *sys.argv[2:]],
    stdout=subprocess.DEVNULL,
    stderr=subprocess.PIPE,
    preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_AS, (limit, limit)),
)
err = child.stderr.read()
_, status, usage = os.wait4(child.pid, 0)
sys.stderr.buffer.write(err)
sys.stdout.write(f"{os.waitstatus_to_exitcode(status)} {usage.ru_maxrss // 1024}")
"""


def _run_limited(argv: list[str]) -> tuple[int, str, int]:
    """Run extrutool in a child under the address-space limit: (status, stderr, peak RSS in MB)."""
    done = subprocess.run([sys.executable, "-c", _LIMITED, str(ADDRESS_SPACE), *argv], capture_output=True, check=True)
    code, peak_mb = (int(value) for value in done.stdout.decode().split())
    return code, done.stderr.decode(), peak_mb


@pytest.mark.parametrize("name", MEMORY)
def test_size_lies_are_refused_before_memory_is_allocated(tmp_path, name):
    message = {**REFUSED, **IMAGES}[name]
    expected = (message,) if isinstance(message, str) else message
    for argv in _commands(name, tmp_path):
        code, err, peak_mb = _run_limited(argv)
        assert code == 1 and len(err.strip().splitlines()) == 1, (argv[0], err)
        assert any(m in err for m in expected) and "Traceback" not in err, (argv[0], err)
        assert peak_mb < PEAK_RSS_MB, f"{argv[0]}: peak resident memory {peak_mb} MB"


def test_the_memory_check_can_fail(tmp_path):
    """The limit and the measurement are real: a child that does allocate is caught by both."""
    code, err, _ = _run_limited(["bake", str(GOOD / "shape.png"), "-o", str(tmp_path / "m.png")])
    assert code == 0, err  # an ordinary command runs within the limit
    script = "import numpy; numpy.ones(2 << 30, numpy.uint8)"
    child = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        check=False,
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE)),
    )
    assert child.returncode != 0 and b"MemoryError" in child.stderr


def _gltf_with_data_uri(folder: Path, payload_bytes: int) -> Path:
    """A valid .gltf whose buffer is a base64 data URI of ``payload_bytes`` (the quad, padded)."""
    import pygltflib

    gltf = pygltflib.GLTF2().load(str(GOOD / "quad.glb"))
    blob = gltf.binary_blob()
    blob += b"\0" * (payload_bytes - len(blob))
    gltf.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    gltf.buffers[0].byteLength = len(blob)
    gltf._glb_data = None
    path = folder / "padded.gltf"
    path.write_text(json.dumps(json.loads(gltf.to_json())))
    return path


def test_limits_are_flags_with_defaults_for_ordinary_assets(gl, tmp_path, capfd):
    stripes = np.where(np.arange(1200) % 7 == 0, 255, 0).astype(np.uint8)
    big = write_image(np.tile(stripes, (1200, 1)), tmp_path / "big.png")
    padded = _gltf_with_data_uri(tmp_path, 3 << 20)
    padded_obj = tmp_path / "padded.obj"
    padded_obj.write_bytes((GOOD / "quad.obj").read_bytes() + b"# padding\n" * 200_000)  # 2 MB of comments
    out = tmp_path / "out"
    out.mkdir()
    cases = [
        (
            ["apply", str(padded_obj), "-m", str(GOOD / "map.png"), "-o", str(out / "a.glb"), "--depth", "0.05"],
            ["--max-file-mb", "1"],
            "--max-file-mb",
        ),
        (["bake", str(big), "-o", str(out / "m.png")], ["--max-image-pixels", "1000000"], "--max-image-pixels"),
        (["bake", str(big), "-o", str(out / "m.png")], ["--max-image-mb", "4"], "--max-image-mb"),
        (
            ["preview", str(padded), "-o", str(out / "p.png"), "--size", "32x32"],
            ["--max-data-uri-mb", "2"],
            "--max-data-uri-mb",
        ),
        (
            ["preview", str(GOOD / "quad.glb"), "-o", str(out / "p.png"), "--size", "32x32"],
            ["--max-triangles", "1"],
            "--max-triangles",
        ),
        (
            ["preview", str(padded), "-o", str(out / "p.png"), "--size", "32x32"],
            ["--max-file-mb", "1"],
            "--max-file-mb",
        ),
    ]
    for argv, lowered, flag in cases:
        assert main(argv) == 0, capfd.readouterr().err  # the defaults let an ordinary asset through
        for path in out.iterdir():
            path.unlink()
        assert main([*argv, *lowered]) == 1
        err = capfd.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and f"(raise it with {flag})" in err, err
        assert not list(out.iterdir())
    assert main(["bake", str(big), "-o", str(out / "m.png"), "--max-image-pixels", "0"]) == 2
    deliberately_invalid(padded)


URI_CASES = sorted(name for name in REFUSED if name.startswith(("buffer-", "image-")))


@pytest.mark.parametrize("name", URI_CASES)
def test_validate_never_reads_what_a_hostile_uri_names(gltf_validator, capfd, name):
    """The Khronos validator reads a .gltf's external resources itself: extrutool's runner gives it
    only files inside the asset's folder, so it reports the URI refused instead of validating
    bytes read from elsewhere (it once reported index values of ../good/quad.glb)."""
    assert main(["validate", "--json", str(HOSTILE / name)]) == 1
    report = json.loads(capfd.readouterr().out)
    codes = {m["code"] for m in report["messages"]}
    refused = [m for m in report["messages"] if m["code"] == "IO_ERROR"]
    assert refused and all("refused:" in m["message"] for m in refused), report["messages"]
    assert not {c for c in codes if c.startswith("ACCESSOR_") or c.startswith("IMAGE_")}, codes
    assert report["schema_problem"] == REFUSED[name] or REFUSED[name] in report["schema_problem"]


def test_validate_reads_resources_inside_the_asset_folder(gltf_validator, tmp_path, capfd):
    import pygltflib

    gltf = pygltflib.GLTF2().load(str(GOOD / "quad.glb"))
    (tmp_path / "quad.bin").write_bytes(gltf.binary_blob())
    gltf.buffers[0].uri = "quad.bin"
    gltf._glb_data = None
    (tmp_path / "quad.gltf").write_text(gltf.to_json())
    assert main(["validate", "--json", str(tmp_path / "quad.gltf")]) == 0, capfd.readouterr()
    report = json.loads(capfd.readouterr().out)
    assert report["errors"] == 0 and report["extrusion_materials"] == 1


def _quad_gltf_with(folder: Path, name: str, tail: str) -> Path:
    """The good quad as a .gltf (its buffer a data URI) with ``tail`` as its top-level extras."""
    import pygltflib

    gltf = pygltflib.GLTF2().load(str(GOOD / "quad.glb"))
    blob = gltf.binary_blob()
    document = json.loads(gltf.to_json())
    document["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    text = json.dumps(document)
    path = folder / name
    path.write_text(text[:-1] + f', "extras": {tail}}}')
    return deliberately_invalid(path)


@pytest.mark.parametrize(
    ("name", "tail", "says"),
    [
        ("deep.gltf", "[" * 200_000 + "]" * 200_000, "JSON nests more than 100 levels deep"),
        ("deep-for-deepcopy.gltf", "[" * 600 + "]" * 600, "JSON nests more than 100 levels deep"),
        ("nan.gltf", '{"weight": NaN}', "NaN is not a JSON number"),
        ("infinity.gltf", '{"weight": -Infinity}', "-Infinity is not a JSON number"),
    ],
)
def test_json_that_python_parses_but_glTF_forbids_is_refused_in_one_line(gl, tmp_path, capfd, name, tail, says):
    """Nesting thousands deep ended in a RecursionError traceback (json, then copy.deepcopy in
    apply); NaN and Infinity, which Python's parser accepts, passed preview and crashed apply's writer."""
    path = _quad_gltf_with(tmp_path, name, tail)
    for argv in (
        ["preview", str(path), "-o", str(tmp_path / "p.png"), "--size", "32x32"],
        ["apply", str(path), "-m", str(GOOD / "map.png"), "-o", str(tmp_path / "a.glb"), "--depth", "0.05"],
        ["validate", str(path)],
    ):
        status = main(argv)
        err = capfd.readouterr().err.strip().splitlines()
        assert status == 1 and len(err) == 1 and says in err[0] and name in err[0], (argv[0], err)
    assert not (tmp_path / "p.png").exists() and not (tmp_path / "a.glb").exists()


def test_validate_refuses_a_fifo_for_a_buffer_rather_than_wait_on_it(gltf_validator, tmp_path):
    """node would block reading a FIFO until the validator's time limit; it is no regular file."""
    import pygltflib

    gltf = pygltflib.GLTF2().load(str(GOOD / "quad.glb"))
    os.mkfifo(tmp_path / "quad.bin")
    gltf.buffers[0].uri = "quad.bin"
    gltf._glb_data = None
    (tmp_path / "quad.gltf").write_text(gltf.to_json())
    # The timeout only keeps a regression from hanging the suite: the check is the message.
    done = subprocess.run(
        [sys.executable, "-m", "extrutool", "validate", str(tmp_path / "quad.gltf")],
        capture_output=True,
        text=True,
        timeout=100,
        check=False,
    )
    assert done.returncode == 1
    assert "IO_ERROR" in done.stdout and "quad.bin is not a regular file" in done.stdout, done.stdout
