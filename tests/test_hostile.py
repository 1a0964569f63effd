"""Untrusted assets (tests/corpus/hostile/, made by tests/corpus/make_corpus.py): URIs that
climb out of the asset's folder, absolute paths, a symbolic link out, file: and network schemes,
images that declare gigapixels, accessors and chunks whose lengths lie, a billion triangles.

Every reader refuses each with exit status 1 and one line naming the file. No network request is
made: the commands run where no socket of any family can be made (tests/no_network.py), and a
control shows that this stops a UDP send. The memory-hungry lies and the decompression bombs are
run in a child process under a 1 GiB address-space limit and a CPU-time limit, and its peak
resident memory must stay small. The largest (a 16 GiB PNG bomb, an OBJ of 12 million faces, an
8192² map) are made at test time in a temporary folder, not committed.
"""

from __future__ import annotations

import base64
import contextlib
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
from extrutool.core.errors import InputError, InternalError
from extrutool.core.images import write_image
from extrutool.core.limits import limits_in_effect

from . import no_network as network_guard
from .conftest import deliberately_invalid
from .corpus import make_corpus
from .formats import png_chunks

CORPUS = Path(__file__).parent / "corpus"
HOSTILE, GOOD = CORPUS / "hostile", CORPUS / "good"
ADDRESS_SPACE = 1 << 30  # the child's limit: what a refused input may at most make us reserve
PEAK_RSS_MB = 600  # a preview of a small asset peaks near 250 MB (interpreter, numba, Mesa)
# The child's CPU-time limit. A refusal takes 1 to 4 s of CPU, most of it starting up; a bomb left
# to libpng costs tens of seconds, so an unbounded inflation fails the test.
CPU_SECONDS = 20
REPOSITORY = Path(__file__).resolve().parent.parent
BOMB = "(a decompression bomb)"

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
    # OpenImageIO's words where it reads the header; extrutool's where the map's is read first
    "huge-map-jpeg.glb": ("claims a 3433 MB image", "image is 60000x60000 (3,600,000,000 pixels), over the limit"),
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
    "bomb-map.glb": BOMB,
    "fractional-count.glb": "accessors[0].count must be a non-negative integer, not 4.5",
    "nan-extras.glb": "NaN is not a JSON number",
    "huge-number.glb": "1e400 is out of a double's range",
    "lying-header.ply": "PLY header declares 1,000,000,000 'vertex' elements, 1 'face' elements, more than its 0 bytes",
    "not-an-stl.stl": "not ASCII (no 'solid' near its start), and not binary (its header declares 1,000",
}
IMAGES = {
    "huge-declared.jpg": "claims a 3433 MB image",
    "huge-declared.tif": "claims a 9536 MB image",
    "huge-declared.exr": TOO_LARGE,
    "texture-bomb.png": "over the limit of 67,108,864",
    "png-bomb.png": "PNG image data inflates to more than 1 MiB, while its header declares 2 bytes " + BOMB,
}
#: What is only read by some commands: the material file beside an OBJ; views that only
#: commands rewriting the asset copy (a preview reads them in place); mesh files, which only
#: apply and unwrap read (preview renders glTF).
NOT_AN_INPUT = {"texture-bomb.mtl"}
ONLY = {
    "many-views.glb": ("apply", "unwrap"),
    "texture-bomb.obj": ("apply", "unwrap"),
    "lying-header.ply": ("apply", "unwrap"),
    "not-an-stl.stl": ("apply", "unwrap"),
}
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
def no_network():
    """No socket of any family can be made while the test runs (:mod:`tests.no_network`), and
    any attempt fails the test, even one the code under test caught and ignored."""
    attempts, uninstall = network_guard.install()
    try:
        yield attempts
    finally:
        uninstall()
    assert not attempts, f"network calls were made: {attempts}"


def test_the_network_guard_stops_a_udp_send():
    """The control: under the guard a UDP datagram to a socket listening on 127.0.0.1 cannot be
    sent (the socket cannot be made), and none arrives; without it, the same send arrives."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as listener:
        listener.bind(("127.0.0.1", 0))
        listener.settimeout(0.5)
        address = listener.getsockname()
        attempts, uninstall = network_guard.install()
        try:
            with pytest.raises(network_guard.NetworkAttempt):
                socket.socket(socket.AF_INET, socket.SOCK_DGRAM).sendto(b"guarded", address)
            for attempt in (
                lambda: __import__("_socket").socket(socket.AF_INET, socket.SOCK_DGRAM),
                lambda: socket.socket(socket.AF_UNIX, socket.SOCK_STREAM),
                lambda: socket.socketpair(),
                lambda: socket.getaddrinfo("example.invalid", 80),
                lambda: socket.create_connection(address),
            ):
                with pytest.raises(network_guard.NetworkAttempt):
                    attempt()
        finally:
            uninstall()
        assert len(attempts) == 6
        with pytest.raises(TimeoutError):
            listener.recvfrom(64)  # nothing was sent
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            sender.sendto(b"unguarded", address)
        assert listener.recvfrom(64)[0] == b"unguarded"  # the send the guard stopped does work


def test_a_reader_that_sends_a_datagram_before_refusing_is_caught(gl, tmp_path, capfd, monkeypatch):
    """A reader that sends a UDP datagram and then refuses the http: URI, as it should, and even
    swallows the guard's exception, still fails the hostile tests: the guard records the attempt."""
    from extrutool.gltf.reader import GltfReader

    refuse_uri = GltfReader._external

    def leaky(self, uri, what):
        with contextlib.suppress(Exception):  # a careless reader's broad except hides nothing from the guard
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM).sendto(uri.encode()[:64], ("127.0.0.1", 9))
        return refuse_uri(self, uri, what)

    monkeypatch.setattr(GltfReader, "_external", leaky)
    attempts, uninstall = network_guard.install()
    try:
        status = main(["preview", str(HOSTILE / "buffer-http.gltf"), "-o", str(tmp_path / "p.png"), "--size", "8x8"])
    finally:
        uninstall()
    assert status == 1 and "refusing to fetch it" in capfd.readouterr().err  # the refusal itself looks right
    assert attempts and "SOCK_DGRAM" in attempts[0]  # and the guard saw the datagram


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
# extrutool runs there with the network guard armed (network_guard.CHILD_PRELUDE), under the
# address-space limit and a CPU-time limit (a child past it is killed by SIGXCPU).
_LIMITED = """
import os, resource, subprocess, sys
limit, cpu, prelude, repository = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]

def limits():
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))

child = subprocess.Popen(
    [sys.executable, "-c", prelude, repository, *sys.argv[5:]],
    stdout=subprocess.DEVNULL,
    stderr=subprocess.PIPE,
    preexec_fn=limits,
)
err = child.stderr.read()
_, status, usage = os.wait4(child.pid, 0)
sys.stderr.buffer.write(err)
sys.stdout.write(f"{os.waitstatus_to_exitcode(status)} {usage.ru_maxrss // 1024}")
"""


def _run_limited(argv: list[str], timeout: float | None = None) -> tuple[int, str, int]:
    """Run extrutool in a child under the address-space and CPU-time limits, with no network:
    (status, stderr, peak RSS in MB). ``timeout`` only keeps a child that blocks (using no CPU)
    from hanging the suite."""
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            _LIMITED,
            str(ADDRESS_SPACE),
            str(CPU_SECONDS),
            network_guard.CHILD_PRELUDE,
            str(REPOSITORY),
            *argv,
        ],
        capture_output=True,
        check=True,
        timeout=timeout,
    )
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
    """The limits and the measurement are real: a child that does allocate is caught by the
    address-space limit, one that computes on by the CPU-time limit."""
    code, err, _ = _run_limited(["bake", str(GOOD / "shape.png"), "-o", str(tmp_path / "m.png")])
    assert code == 0, err  # an ordinary command runs within the limits
    script = "import numpy; numpy.ones(2 << 30, numpy.uint8)"
    child = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        check=False,
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE)),
    )
    assert child.returncode != 0 and b"MemoryError" in child.stderr
    spin = subprocess.run(
        [sys.executable, "-c", "while True: pass"],
        capture_output=True,
        check=False,
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_CPU, (1, 2)),
    )
    assert spin.returncode == -24  # SIGXCPU


def _png_bomb_16_gib(folder: Path) -> Path:
    """A 1x1 PNG whose IDAT inflates to 16 GiB (a 16 MB file)."""
    path = folder / "bomb-16g.png"
    path.write_bytes(make_corpus.png_bomb(16 << 30))
    return path


def _obj_of_many_faces(folder: Path) -> Path:
    """An OBJ of 12 million face lines (96 MB): trimesh would take some 4 GB to parse it."""
    path = folder / "many-faces.obj"
    with path.open("wb") as stream:
        stream.write(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\n")
        for _ in range(12):
            stream.write(b"f 1 2 3\n" * 1_000_000)
    return path


def _map_of_8192(folder: Path) -> Path:
    """The extruded quad whose map is an 8192² RGBA PNG (in the limits; 1 GiB decoded), where
    the extras say the map is 64x64: its header shows it cannot be the map."""
    side = 8192
    png = make_corpus.png_bomb(make_corpus.png_data_size(side, side, 6), side, side, colour_type=6)
    path = folder / "map-8192.glb"
    path.write_bytes(make_corpus._glb_with_map_image((GOOD / "quad.glb").read_bytes(), png))
    return deliberately_invalid(path)


#: Made at test time: (maker, commands, what the one line must say).
GENERATED = {
    "bomb-16g.png": (_png_bomb_16_gib, ("bake", "apply"), BOMB),
    "many-faces.obj": (
        _obj_of_many_faces,
        ("apply",),
        "mesh of 3 vertex and 12,000,000 face lines would take about 4,372 MiB to parse, over the limit of "
        "4,096 MiB (raise it with --max-mesh-parse-mb)",
    ),
    "map-8192.glb": (_map_of_8192, ("preview",), "names a 8192x8192 image, which cannot hold the 64x64 map"),
}


@pytest.mark.parametrize("name", sorted(GENERATED))
def test_large_hostile_inputs_are_refused_within_the_limits(tmp_path, name):
    """Each cost minutes or gigabytes before: the 16 GiB bomb some 50 s of CPU in libpng, the OBJ
    4 GB in trimesh, the 8192² map a 1 GiB decode before its size was compared."""
    make, commands, says = GENERATED[name]
    path = make(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    for argv in _commands_for(path, out, commands):
        code, err, peak_mb = _run_limited(argv)
        assert code == 1 and len(err.strip().splitlines()) == 1, (argv[0], code, err)
        assert says in err and "Traceback" not in err, (argv[0], err)
        assert peak_mb < PEAK_RSS_MB, f"{argv[0]}: peak resident memory {peak_mb} MB"
        assert not list(out.iterdir())


def _commands_for(path: Path, out: Path, commands: tuple[str, ...]) -> list[list[str]]:
    image = path.suffix == ".png"
    every = {
        "bake": ["bake", str(path), "-o", str(out / "m.png")],
        "apply": ["apply", str(GOOD / "quad.obj"), "-m", str(path), "-o", str(out / "a.glb"), "--depth", "0.05"]
        if image
        else ["apply", str(path), "-m", str(GOOD / "map.png"), "-o", str(out / "a.glb"), "--depth", "0.05"],
        "preview": ["preview", str(path), "-o", str(out / "p.png"), "--size", "32x32"],
    }
    return [every[command] for command in commands]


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
        ("huge-integer.gltf", '{"weight": 1' + "0" * 400 + "}", "is out of a double's range"),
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


def test_a_reader_refuses_a_fifo_or_device_in_place_of_a_resource(tmp_path):
    """preview, apply and unwrap open a .gltf's buffer only if it is a regular file: a FIFO
    would block the read until something writes to it."""
    import pygltflib

    gltf = pygltflib.GLTF2().load(str(GOOD / "quad.glb"))
    os.mkfifo(tmp_path / "quad.bin")
    gltf.buffers[0].uri = "quad.bin"
    gltf._glb_data = None
    asset = tmp_path / "quad.gltf"
    asset.write_text(gltf.to_json())
    out = tmp_path / "out"
    out.mkdir()
    for argv in (  # the two readers: the scene's, and the document's (apply's and unwrap's)
        ["preview", str(asset), "-o", str(out / "p.png"), "--size", "32x32"],
        ["apply", str(asset), "-m", str(GOOD / "map.png"), "-o", str(out / "a.glb"), "--depth", "0.05"],
    ):
        # The timeout only keeps a regression from hanging the suite (a blocked read uses no CPU).
        code, err, _ = _run_limited(argv, timeout=100)
        assert code == 1 and len(err.strip().splitlines()) == 1, (argv[0], err)
        assert "buffer 0: 'quad.bin' is not a regular file" in err, (argv[0], err)
    assert not list(out.iterdir())


# A broken install, as the issue met it: trimesh importing a module nothing declares.
_BROKEN_INSTALL = ModuleNotFoundError("No module named 'charset_normalizer'")


def test_an_import_error_inside_trimesh_is_an_internal_error_not_a_refusal(tmp_path, capfd, monkeypatch):
    """A dependency's failure that no input can cause is reported as extrutool's (status 3), so
    fuzzing never counts a crash or a broken install as a clean refusal; a malformed file is
    still refused as one (status 1)."""
    import trimesh

    from extrutool.gltf.document import load_document
    from extrutool.gltf.mesh import load_mesh

    def broken(*args, **kwargs):
        raise _BROKEN_INSTALL

    monkeypatch.setattr(trimesh, "load", broken)
    for read in (load_mesh, load_document):
        with pytest.raises(InternalError, match="ModuleNotFoundError: No module named 'charset_normalizer'"):
            read(GOOD / "quad.obj")
    argv = ["apply", str(GOOD / "quad.obj"), "-m", str(GOOD / "map.png"), "-o", str(tmp_path / "a.glb")]
    assert main([*argv, "--depth", "0.05"]) == 3
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("extrutool: error: internal error while reading"), err
    assert "not a problem with the input" in err[0] and not (tmp_path / "a.glb").exists()
    monkeypatch.undo()
    malformed = tmp_path / "malformed.obj"
    malformed.write_bytes(b"v 0 0\nf 1 2 3\n")  # vertices without 3 coordinates
    with pytest.raises(InputError) as refused:
        load_mesh(malformed)
    assert not isinstance(refused.value, InternalError)


def test_pygltflib_failing_on_sound_json_is_an_internal_error(tmp_path, monkeypatch):
    """The JSON's shapes are checked before pygltflib reads it, so an AttributeError there is
    pygltflib's (or extrutool's) bug; the same shapes pygltflib failed on are refused, naming the place."""
    import pygltflib

    from extrutool.gltf.reader import parse_gltf_bytes

    quad = (GOOD / "quad.glb").read_bytes()
    shapes = {
        '{"asset": {"version": "2.0"}, "meshes": [5]}': "meshes[0] must be an object, not 5",
        '{"asset": {"version": "2.0"}, "extras": 5}': "extras is 5: extrutool reads only extras that are objects",
        '{"asset": {"version": "2.0"}, "accessors": [{"sparse": {"indices": 5}}]}': "sparse.indices must be",
        '{"asset": {"version": "2.0"}, "nodes": [{"mesh": 1.5}]}': "nodes[0].mesh must be a non-negative integer",
        "[]": "its JSON is an array of 0 items, not an object",
    }
    for text, says in shapes.items():
        with pytest.raises(InputError, match=re_escape(says)) as refused:
            parse_gltf_bytes(text.encode(), tmp_path / "shape.gltf")
        assert not isinstance(refused.value, InternalError)
    gltf, _ = parse_gltf_bytes(b'{"asset": {"version": "2.0"}, "nodes": [{"mesh": 1.0}]}', tmp_path / "whole.gltf")
    assert gltf.nodes[0].mesh == 1  # a whole number written with a fraction is an integer (JSON Schema)

    def crash(*args, **kwargs):
        raise AttributeError("'NoneType' object has no attribute 'items'")

    monkeypatch.setattr(pygltflib.GLTF2, "load_from_bytes", crash)
    with pytest.raises(InternalError, match="AttributeError"):
        parse_gltf_bytes(quad, GOOD / "quad.glb")


def re_escape(text: str) -> str:
    import re

    return re.escape(text)


def _obj_lines(path: Path) -> dict[str, int]:
    """The ground truth for the byte scan: the file's lines, split and counted one by one."""
    counts = dict.fromkeys(("v", "vt", "vn", "f"), 0)
    for line in path.read_bytes().split(b"\n"):
        words = line.split(None, 1)
        if line[:1] not in (b" ", b"\t") and words and words[0].decode() in counts and len(words[0]) < len(line):
            counts[words[0].decode()] += 1
    return counts


def test_obj_line_counts_match_the_lines_across_chunk_boundaries(tmp_path, monkeypatch):
    from extrutool.gltf import mesh

    rng = np.random.default_rng(19)
    kinds = [b"v 0 0 0", b"v\t1 2 3", b"vt 0 0", b"vn 0 0 1", b"f 1 2 3", b"f\t1 2 3 4", b"# f 1 2 3", b"vp 1", b"fo 1"]
    text = b"\n".join(kinds[i] for i in rng.integers(0, len(kinds), 3000))
    path = tmp_path / "lines.obj"
    path.write_bytes(text)
    truth = {kind.encode(): count for kind, count in _obj_lines(path).items()}
    assert truth[b"f"] > 300 and truth[b"v"] > 300
    for chunk in (1, 2, 3, 7, 64, 1 << 20):  # every boundary a pattern can straddle
        monkeypatch.setattr(mesh, "_SCAN_CHUNK", chunk)
        assert mesh._obj_line_counts(path) == truth, chunk


def test_mesh_files_are_refused_from_their_own_counts_before_trimesh_parses_them(tmp_path, monkeypatch):
    """OBJ, PLY and STL files are held to the triangle limit and the parse-memory limit from
    the counts they give, and refused before trimesh is called at all."""
    import trimesh

    from extrutool.gltf.mesh import load_trimesh_scene

    obj = tmp_path / "faces.obj"
    obj.write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\n" + b"f 1 2 3\n" * 1000)
    ply = tmp_path / "faces.ply"
    ply.write_bytes(
        b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        b"property float z\nelement face 1000\nproperty list uchar int vertex_indices\nend_header\n"
        + np.zeros(9, np.float32).tobytes()
        + (b"\x03" + np.array([0, 1, 2], np.int32).tobytes()) * 1000
    )
    binary_stl = tmp_path / "faces.stl"
    binary_stl.write_bytes(b"\0" * 80 + (1000).to_bytes(4, "little") + b"\0" * 50 * 1000)
    ascii_stl = tmp_path / "ascii.stl"
    facet = b"facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
    ascii_stl.write_bytes(b"solid x\n" + facet * 1000 + b"endsolid x\n")
    files = (obj, ply, binary_stl, ascii_stl)
    for path in files:  # within the defaults they read
        assert len(load_trimesh_scene(path).geometry) == 1, path

    def parsed(*args, **kwargs):
        raise AssertionError("trimesh was asked to parse a file its counts refuse")

    monkeypatch.setattr(trimesh, "load", parsed)
    with limits_in_effect(triangles=999):
        for path in files:
            with pytest.raises(
                InputError,
                match=r"declares 1,000 faces, over the limit of 999 triangles \(raise it with --max-triangles\)",
            ):
                load_trimesh_scene(path)
    with limits_in_effect(mesh_parse_bytes=100_000):
        for path in files:
            with pytest.raises(
                InputError, match=r"over the limit of 100,000 bytes \(raise it with --max-mesh-parse-mb\)"
            ):
                load_trimesh_scene(path)


def _apply_times(source: Path, maps: list[Path], folder: Path) -> list[Path]:
    """``source`` applied with each map in turn, each onto the previous output."""
    outputs, current = [], source
    for number, map_path in enumerate(maps, 1):
        out = folder / f"applied-{number}.glb"
        assert main(["apply", str(current), "-m", str(map_path), "-o", str(out), "--depth", "0.05"]) == 0
        outputs.append(out)
        current = out
    return outputs


def _unreferenced(path: Path) -> dict[str, set[int]]:
    """Images, textures and samplers of a .glb that nothing refers to, from its raw JSON (a walk
    of its own, not the pruning's): textures by every "index" under materials, images by every
    "source" under textures, samplers by every texture's "sampler"."""
    import struct

    data = path.read_bytes()
    document = json.loads(data[20 : 20 + struct.unpack_from("<I", data, 12)[0]])

    def values(node: object, key: str) -> set[int]:
        found, pending = set(), [node]
        while pending:
            item = pending.pop()
            if isinstance(item, dict):
                found |= {item[key]} if isinstance(item.get(key), int) else set()
                pending.extend(item.values())
            elif isinstance(item, list):
                pending.extend(item)
        return found

    referenced = {
        "textures": values(document.get("materials", []), "index"),
        "images": values(document.get("textures", []), "source"),
        "samplers": {t["sampler"] for t in document.get("textures", []) if "sampler" in t},
    }
    return {name: set(range(len(document.get(name, [])))) - used for name, used in referenced.items()}


def test_applying_again_replaces_the_fallbacks_and_leaves_no_orphans(gl, tmp_path):
    """Applying onto an extruded asset kept the old fallback mask and normal map and added three
    orphan images each time (117 -> 175 -> 233 KB). Now the second and third applies are the
    size of the first, nothing is unreferenced, and plain viewers see the last map's shapes."""
    from extrutool.core.images import read_image

    disk = np.hypot(*np.mgrid[-31.5:32, -31.5:32]) < 20  # another shape than map.png's
    write_image(np.where(disk, 255, 0).astype(np.uint8), tmp_path / "disk.png")
    other = tmp_path / "other.png"
    assert main(["bake", str(tmp_path / "disk.png"), "-o", str(other)]) == 0
    first, second, third = _apply_times(GOOD / "quad.obj", [GOOD / "map.png", GOOD / "map.png", other], tmp_path)
    (tmp_path / "once").mkdir()
    (once,) = _apply_times(GOOD / "quad.obj", [other], tmp_path / "once")
    size = first.stat().st_size
    assert abs(second.stat().st_size - size) <= 0.03 * size, (size, second.stat().st_size)
    assert abs(third.stat().st_size - once.stat().st_size) <= 0.03 * once.stat().st_size
    for path in (first, second, third):
        assert _unreferenced(path) == {"textures": set(), "images": set(), "samplers": set()}, path

    def fallback_pixels(path: Path) -> list[np.ndarray]:
        import pygltflib

        gltf = pygltflib.GLTF2().load(str(path))
        material = gltf.materials[0]
        pixels = []
        for info in (material.pbrMetallicRoughness.baseColorTexture, material.normalTexture):
            image = gltf.images[gltf.textures[info.index].source]
            view = gltf.bufferViews[image.bufferView]
            blob = gltf.binary_blob()[view.byteOffset : view.byteOffset + view.byteLength]
            (tmp_path / "fallback.png").write_bytes(blob)
            pixels.append(read_image(tmp_path / "fallback.png").pixels)
        return pixels

    # The third apply's fallbacks are the other map's, exactly as one apply of it gives them.
    for got, expected in zip(fallback_pixels(third), fallback_pixels(once), strict=True):
        assert np.array_equal(got, expected)
    assert not np.array_equal(fallback_pixels(first)[0], fallback_pixels(once)[0])  # the maps differ


def test_a_validator_crash_is_reported_with_nodes_error_and_status(gltf_validator, tmp_path):
    """node ends an uncaught exception's report with its version ("Node.js v20.20.2"), which was
    all the message said; it now names the error and how node ended. Real node processes crash
    here as the validator's would: an exception, a thrown string, running out of memory."""
    import shutil

    from extrutool.gltf.validate import _validator_reports

    crashes = {
        "null.validate()": ("node exited with status 1: TypeError: Cannot read properties of null", 1),
        "throw 'boom'": ("node exited with status 1: boom", 1),
        "a = []; for (;;) a.push(new Array(1e6).fill(1))": (
            "FATAL ERROR: Reached heap limit Allocation failed - JavaScript heap out of memory",
            None,
        ),
    }
    for script, (says, status) in crashes.items():
        process = subprocess.Popen(
            [shutil.which("node"), "--max-old-space-size=16", "-e", script],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        with pytest.raises(InputError) as crashed:
            _validator_reports(process, [GOOD / "quad.glb"])
        message = crashed.value.message
        assert message.startswith("the glTF-Validator could not read the file (node ") and says in message, message
        assert "Node.js v" not in message
        if status is None:  # node aborts: a signal, or the shell's 128 + 6
            assert "killed by signal 6" in message or "status 134" in message, message


def test_png_data_size_is_what_real_pngs_inflate_to(tmp_path):
    """The bound on a PNG's inflation is its header's size, computed from the specification:
    checked against what a real encoder's PNGs inflate to (OpenImageIO's), byte for byte, for
    every colour type and depth, and for interlaced ones against what libpng will decode."""
    import struct
    import zlib

    from extrutool.core.images import encode_image, png_data_size, read_image

    def header_and_data(data: bytes) -> tuple[tuple[int, ...], int]:
        chunks = png_chunks(data)
        idat = b"".join(body for kind, body in chunks if kind == b"IDAT")
        return struct.unpack(">IIBBBBB", dict(chunks)[b"IHDR"]), len(zlib.decompress(idat))

    rng = np.random.default_rng(7)
    checked = set()
    for width, height in ((1, 1), (7, 3), (13, 17), (64, 5)):
        for channels in (1, 2, 3, 4):
            for dtype in (np.uint8, np.uint16):
                top = np.iinfo(dtype).max
                pixels = rng.integers(0, top, (height, width, channels), endpoint=True).astype(dtype)
                path = tmp_path / "real.png"
                encode_image(pixels, path)
                (w, h, depth, colour, _, _, interlace), inflated = header_and_data(path.read_bytes())
                assert png_data_size(w, h, depth, colour, interlace == 1) == inflated, (w, h, depth, colour)
                checked.add((colour, depth))
                # Adam7, which OpenImageIO does not write: libpng, decoding, is the judge. It reads
                # an interlaced image of exactly the computed size, and refuses one a byte short.
                adam7 = png_data_size(w, h, depth, colour, True)
                for size, reads in ((adam7, True), (adam7 - 1, False)):
                    path.write_bytes(make_corpus.png_bomb(size, w, h, colour, bit_depth=depth, interlaced=True))
                    if reads:
                        assert read_image(path).pixels.max() == 0, (w, h, depth, colour)
                    else:
                        with pytest.raises(InputError):
                            read_image(path)
    assert checked == {(c, d) for c in (0, 2, 4, 6) for d in (8, 16)}


def test_a_jpeg_of_thousands_of_scans_is_refused_before_decoding(tmp_path):
    """Each scan of a progressive JPEG is a pass over the whole image: 501 of them are refused
    from the markers, before libjpeg sees the file."""
    from extrutool.core.images import MAX_JPEG_SCANS, check_compressed_data, read_image

    plain = make_corpus._image_file(np.zeros((8, 8, 1), np.uint8), ".jpg")
    assert plain.count(b"\xff\xda") == 1
    many = plain[:-2] + b"\xff\xda\x00\x02" * MAX_JPEG_SCANS + plain[-2:]
    path = tmp_path / "scans.jpg"
    path.write_bytes(many)
    with pytest.raises(InputError, match=f"JPEG has more than {MAX_JPEG_SCANS} scans"):
        read_image(path)
    path.write_bytes(plain[:-2] + b"\xff\xda\x00\x02" * (MAX_JPEG_SCANS - 1) + plain[-2:])
    check_compressed_data(path, path)  # at the limit: left for libjpeg to judge


def test_an_ascii_stl_in_another_encoding_is_read_without_guessing_it(tmp_path):
    """trimesh guesses a non-UTF-8 file's encoding with charset_normalizer, which nothing
    declares: the STL reader named that missing module. It decodes the text itself now."""
    from extrutool.gltf.mesh import load_trimesh_scene

    facet = b"facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
    path = tmp_path / "latin.stl"
    path.write_bytes(b"solid caf\xe9\n" + facet + b"endsolid caf\xe9\n")
    (geometry,) = load_trimesh_scene(path).geometry.values()
    assert np.array_equal(np.asarray(geometry.faces).shape, (1, 3))


@pytest.mark.parametrize(
    ("name", "start", "facet_word"),
    [("bom.stl", b"\xef\xbb\xbfsolid t\n", b"endfacet"), ("comment.stl", b"; exported\nSOLID T\n", b"ENDFACET")],
)
def test_ascii_stl_files_trimesh_reads_are_read_and_counted(tmp_path, monkeypatch, name, start, facet_word):
    """A byte-order mark or a line before "solid", and upper-case keywords, are ASCII STL as
    trimesh reads them: not refused as a lying binary file, and their facets counted against
    the limits."""
    from extrutool.gltf.mesh import load_trimesh_scene

    facet = b"facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\n" + facet_word + b"\n"
    path = tmp_path / name
    path.write_bytes(start + facet * 2 + b"endsolid t\n")
    (geometry,) = load_trimesh_scene(path).geometry.values()
    assert np.asarray(geometry.faces).shape == (2, 3)
    with limits_in_effect(triangles=1), pytest.raises(InputError, match="mesh declares 2 faces"):
        load_trimesh_scene(path)


def test_running_out_of_memory_while_reading_is_not_called_a_bad_file(tmp_path, monkeypatch):
    """A MemoryError inside a dependency's parse is the machine's limit: it reaches the CLI's
    own out-of-memory line, not "not a readable mesh (MemoryError)"."""
    import trimesh

    from extrutool.gltf.mesh import load_mesh

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(trimesh, "load", exhausted)
    path = tmp_path / "big.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(MemoryError):
        load_mesh(path)
