"""What the code and docs point a reader to exists: docstrings' cross-references name real
objects, and paths cited in the shaders and docs are files of this repository."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = re.compile(r":(?:class|func|mod|data|meth|attr):`~?(extrutool(?:\.\w+)+)`")
#: Repository paths as prose cites them: a top-level folder, then a file name with its suffix.
CITED_PATH = re.compile(
    r"\b((?:extrutool|shaders|tests|docs|assets)/[\w./-]*\w\.(?:py|glsl|frag|vert|md|cjs|png|json))\b"
)


def _resolve(dotted: str) -> object:
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            value: object = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for name in parts[cut:]:
            value = getattr(value, name)
        return value
    raise ModuleNotFoundError(dotted)


def _references() -> list[tuple[str, str]]:
    found = []
    for path in sorted((ROOT / "extrutool").rglob("*.py")):
        found.extend((str(path.relative_to(ROOT)), ref) for ref in REFERENCE.findall(path.read_text()))
    return sorted(set(found))


@pytest.mark.parametrize(("where", "reference"), _references())
def test_docstring_references_name_real_objects(where, reference):
    try:
        _resolve(reference)
    except (ImportError, AttributeError) as error:
        pytest.fail(f"{where}: {reference} does not exist ({error})")


#: A dotted name in prose: extrutool and at least one attribute (a module, or an API name).
DOTTED = re.compile(r"(?<![\w/.-])(extrutool(?:\.[A-Za-z_]\w*)+)")


def _prose() -> list[Path]:
    generated = re.compile(r"bench-.*\.md$")  # written by the benches: their own words
    docs = [path for path in (ROOT / "docs").glob("*.md") if not generated.match(path.name)]
    shaders = [path for path in (ROOT / "shaders").rglob("*") if path.suffix in (".glsl", ".frag", ".vert")]
    return [ROOT / "README.md", ROOT / "assets" / "README.md", *docs, *shaders]


def _dotted_names() -> list[tuple[str, str]]:
    found = []
    for source in _prose():
        found.extend((str(source.relative_to(ROOT)), name.rstrip(".")) for name in DOTTED.findall(source.read_text()))
    return sorted(set(found))


@pytest.mark.parametrize(("where", "name"), _dotted_names())
def test_names_in_docs_and_shaders_exist(where, name):
    try:
        _resolve(name)
    except (ImportError, AttributeError) as error:
        pytest.fail(f"{where}: {name} does not exist ({error})")


def _cited_paths() -> list[tuple[str, str]]:
    sources = [*(ROOT / "shaders").rglob("*.*"), ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
    found = []
    for source in sources:
        if source.suffix not in (".glsl", ".frag", ".vert", ".md"):
            continue
        found.extend((str(source.relative_to(ROOT)), cited) for cited in CITED_PATH.findall(source.read_text()))
    return sorted(set(found))


def test_cited_paths_exist():
    missing = [f"{where}: {cited}" for where, cited in _cited_paths() if not (ROOT / cited).exists()]
    assert not missing, missing
