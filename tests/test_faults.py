"""A command killed while it writes its output (SIGKILL: no cleanup runs) leaves the old file or
none, never a truncated one. Outputs go to a temporary file beside the target, renamed over it
once complete; the kill is timed from the moment that temporary file appears."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from extrutool.core.images import read_image, write_image

from .conftest import deliberately_invalid

# Kill this long after the temporary output first appears: at once, while it fills, near the end.
KILL_DELAYS_S = (0.0, 0.005, 0.03, 0.1)


@pytest.fixture(scope="module")
def big_shape(tmp_path_factory):
    """A shape large enough that encoding its map takes a while (about a tenth of a second)."""
    folder = tmp_path_factory.mktemp("fault")
    size = 2048
    y, x = np.mgrid[0:size, 0:size]
    shape = ((np.sin(x / 37.0) + np.cos(y / 23.0)) > 0.3).astype(np.uint8) * 255
    return write_image(shape, folder / "shape.png")


def _temporaries(folder: Path, target: Path) -> list[Path]:
    return [p for p in folder.iterdir() if p.name.startswith(f".{target.name}.")]


def _kill_while_writing(argv: list[str], folder: Path, target: Path, delay: float) -> bool:
    """Run ``argv``; SIGKILL it ``delay`` seconds after its temporary output appears. Returns
    whether the kill landed while the temporary file was still there (mid-write)."""
    process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not _temporaries(folder, target):
            if process.poll() is not None or time.monotonic() > deadline:
                return False
            time.sleep(0.0005)
        time.sleep(delay)
        mid_write = bool(_temporaries(folder, target)) and process.poll() is None
        process.send_signal(signal.SIGKILL)
        process.wait()
        return mid_write
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def _complete_map(path: Path) -> bool:
    return read_image(path).pixels.shape == (2048, 2048, 4)


@pytest.mark.parametrize("existing", [True, False], ids=["over-an-old-map", "no-old-map"])
def test_a_bake_killed_mid_write_leaves_the_old_file_or_none(big_shape, tmp_path, existing):
    target = tmp_path / "map.png"
    old = b""
    if existing:
        write_image(np.full((4, 4, 4), 7, np.uint8), target)
        old = target.read_bytes()
    argv = [sys.executable, "-m", "extrutool", "bake", str(big_shape), "-o", str(target)]
    landed = 0
    for delay in KILL_DELAYS_S:
        mid_write = _kill_while_writing(argv, tmp_path, target, delay)
        landed += mid_write
        # Killed mid-write: the old map, or none. Killed after the rename (a fast machine): the
        # whole new one. Never anything in between.
        if existing and target.read_bytes() != old:
            assert not mid_write and _complete_map(target), f"killed {delay} s into the write: a partial map"
            target.write_bytes(old)
        elif not existing and target.exists():
            assert not mid_write and _complete_map(target), f"killed {delay} s into the write: a partial map"
            target.unlink()
        for leftover in _temporaries(tmp_path, target):  # what a SIGKILL cannot clean up: hidden, never the target
            assert leftover.name.endswith(".tmp.png")
            leftover.unlink()
    assert landed >= 2, "too few kills landed mid-write to test anything"
    # And left alone, the same command replaces the file whole.
    subprocess.run(argv, check=True, capture_output=True)
    assert _complete_map(target)
    assert not _temporaries(tmp_path, target)


def test_a_killed_write_of_every_output_kind_leaves_no_partial_target(tmp_path):
    """The same guarantee for .glb and preview outputs: every command writes through one
    function (fileio.atomic_output); a write that dies after filling the temporary file and
    before the rename leaves the target as it was."""
    code = (
        "import os, signal, sys\n"
        "from extrutool.core import fileio\n"
        "with fileio.atomic_output(sys.argv[1]) as tmp:\n"
        "    tmp.write_bytes(b'half a new file')\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    for name in ("asset.glb", "preview.png", "map.exr"):
        target = deliberately_invalid(tmp_path / name)
        target.write_bytes(b"the old file")
        result = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True, check=False)
        assert result.returncode == -signal.SIGKILL
        assert target.read_bytes() == b"the old file"
        (leftover,) = _temporaries(tmp_path, target)  # the one thing a SIGKILL leaves: hidden, never the target
        leftover.unlink()
    assert sorted(os.listdir(tmp_path)) == ["asset.glb", "map.exr", "preview.png"]
