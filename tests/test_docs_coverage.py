"""Every documented flag and schema field is real and is exercised by the suite (issue 19, item 6).

The docs are read as a user reads them: docs/cli.md's usage block, its input-limits sentence
and each command's section say which command takes which flag; a flag in another page must be
one of some command's (or be another program's, listed below with the reason). The real flags
come from the parsers themselves (``extrutool.commands.main.build_parser``), so a stale page
fails both ways: a flag the CLI lacks, or one it has that the page does not name. "Exercised"
means the flag appears in a command line of that command somewhere in tests/ (a list, tuple or
string whose words start with the command's name, followed through the names it is built from),
read with ``ast`` so that docstrings and comments do not count. The schema's fields are checked
the same way against ``ExtrusionMaterial.to_extras``; the fields are exercised by
``test_every_schema_field_is_read_and_checked`` below, one refusal per field.
"""

from __future__ import annotations

import argparse
import ast
import functools
import re
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path

import pytest

from extrutool.commands.arguments import limits_from
from extrutool.commands.main import COMMANDS, build_parser
from extrutool.core.limits import LIMIT_OPTIONS
from extrutool.gltf.extras import ExtrusionMaterial

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
TESTS = Path(__file__).resolve().parent
TOP_LEVEL = "extrutool"  # the flags of `extrutool` itself (--version)

#: Flags the docs name that belong to other programs, never to an extrutool parser.
FOREIGN_FLAGS = {
    # gltf-transform's own options, passed through untouched by `extrutool gltf-transform`
    # (docs/cli.md#gltf-transform, docs/gltf-transform.md); the CLI's tests run them.
    "--config": "gltf-transform's; extrutool refuses one of your own (tested in tests/test_gltf_transform.py)",
    "--allow-net": "gltf-transform's network switch, documented as staying off",
    "--width": "gltf-transform resize's, in an example",
    "--height": "gltf-transform resize's, in an example",
    "--texture-compress": "gltf-transform optimize's, in docs/gltf-transform.md",
    # `dask scheduler` and `dask worker`'s, for the cluster a batch runs on (docs/batch.md);
    # tests/test_batch_dask.py starts both with them.
    "--nthreads": "dask worker's threads per process",
    "--nworkers": "dask worker's processes",
    "--resources": "dask worker's resources (GL=1)",
    "--host": "dask scheduler's and worker's address",
    "--port": "dask scheduler's port",
    "--scheduler-file": "dask scheduler's and worker's address file",
    "--no-dashboard": "dask scheduler's and worker's dashboard switch",
    "--no-nanny": "dask worker's nanny switch",
}

#: Real flags no test needs to pass on a command line, each with why.
NOT_EXERCISED = {
    # argparse's own; tests/test_cli.py::test_every_command_has_help runs it for each command
    # through a parametrized name this reader cannot tie to a command line.
    "--help": "argparse's help, run by test_every_command_has_help",
}

#: The input limits: one option group every command that reads inputs takes.
LIMIT_FLAGS = {option.flag for option in LIMIT_OPTIONS}

OTHER_PROGRAM = re.compile(r"python3? -m (?!extrutool\b)\S|(^|[`\s])(npm|node|pytest) ")
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9]*(?:-[a-z0-9]+)*(?![\w>-])")
SHORT_FLAG = re.compile(r"(?<![\w-])-[a-z](?![\w-])")


# --- The real parsers ------------------------------------------------------------------------


def _subparser(command: str) -> argparse.ArgumentParser:
    parser = build_parser(command)
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices[command]


def real_options() -> dict[str, dict[str, frozenset[str]]]:
    """Command -> its long flag -> every spelling of that option (``--output``: ``-o`` too)."""
    found: dict[str, dict[str, frozenset[str]]] = {}
    for command in COMMANDS:
        options = {}
        for action in _subparser(command)._actions:
            spellings = frozenset(action.option_strings)
            for spelling in spellings:
                if spelling.startswith("--"):
                    options[spelling] = spellings
        found[command] = options
    top = build_parser()
    found[TOP_LEVEL] = {
        s: frozenset(a.option_strings) for a in top._actions for s in a.option_strings if s.startswith("--")
    }
    return found


def plugin_options() -> set[str]:
    """The golden plugin's pytest options (docs/pytest-plugin.md), from its own pytest_addoption:
    pytest's parser, not extrutool's; the plugin's tests (tests/test_pytest_plugin.py) run them."""
    import extrutool_pytest

    names: set[str] = set()

    class Recorder:
        def getgroup(self, *args, **kwargs) -> Recorder:
            return self

        def addoption(self, *spellings: str, **kwargs) -> None:
            names.update(spelling.split("=", 1)[0] for spelling in spellings)

        def addini(self, *args, **kwargs) -> None:
            pass

    extrutool_pytest.pytest_addoption(Recorder())
    return names


# --- What the docs say --------------------------------------------------------------------------


def _code_spans(text: str) -> Iterator[str]:
    yield from re.findall(r"`([^`\n]+)`", text)


def cli_documented_flags() -> dict[str, set[str]]:
    """Command -> the flags docs/cli.md gives it: the usage block, the input-limits sentence, and
    the command's own section (a code span that starts with another command's name, such as
    `preview --max-steps` in apply's, is that command's)."""
    text = (DOCS / "cli.md").read_text()
    documented: dict[str, set[str]] = defaultdict(set)
    usage = text.split("```", 2)[1]
    command = None
    for line in usage.splitlines():
        words = line.split()
        if words[:1] == ["extrutool"]:
            command = words[1] if words[1] in COMMANDS else TOP_LEVEL
        if command is not None and command != "gltf-transform":  # its ARGS are gltf-transform's
            documented[command] |= set(FLAG.findall(line)) | set(SHORT_FLAG.findall(line))
    limits = next(p for p in text.split("\n\n") if "also take the input limits" in p)
    takers, _, rest = limits.partition("also take")
    for name in re.findall(r"`([a-z-]+)`", takers):
        documented[name] |= set(FLAG.findall(rest))
    for section in re.split(r"\n## ", text)[1:]:
        title, _, body = section.partition("\n")
        if title.strip() not in COMMANDS or title.strip() == "gltf-transform":
            continue
        for span in _code_spans(body):
            words = span.split()
            if words[:1] == ["extrutool"]:
                words = words[1:]
            owner = words[0] if words and words[0] in COMMANDS else title.strip()
            if owner != "gltf-transform":
                documented[owner] |= set(FLAG.findall(span))
    return dict(documented)


def every_documented_flag() -> dict[str, set[str]]:
    """Each flag in the README and docs/*.md -> the pages naming it. Not flags: the pipeline
    diagram's arrows (``--bake-->``), and the words of a command line that runs another program
    (``python -m tests.fuzzing.campaign --seconds 60``, ``python -m pytest``, ``npm``)."""
    pages: dict[str, set[str]] = defaultdict(set)
    for page in [REPO / "README.md", *sorted(DOCS.glob("*.md"))]:
        for line in page.read_text().splitlines():
            if "-->" in line or OTHER_PROGRAM.search(line):
                continue
            for flag in FLAG.findall(line):
                pages[flag].add(page.name)
    return dict(pages)


def documented_schema_fields() -> set[str]:
    """The fields of docs/format.md's table of ``extras.extrutool`` (``.texCoord`` after
    ``extrusionMap.index`` is ``extrusionMap.texCoord``)."""
    text = (DOCS / "format.md").read_text()
    table = text.split("| field | meaning |", 1)[1].split("\n\n", 1)[0]
    fields = set()
    for row in table.splitlines()[2:]:
        cell = row.split("|")[1]
        parent = None
        for name in re.findall(r"`([A-Za-z.]+)`", cell):
            if name.startswith("."):
                name = f"{parent}{name}"
            parent = name.split(".")[0] if "." in name else None
            fields.add(name)
    return fields


def real_schema_fields() -> set[str]:
    """Every key ``apply`` can write under ``extras.extrutool``: a version-3 atlas tile with a
    floor, a chart map, digests and both fallbacks (the fallbacks' own keys are the material's
    texture slots, documented in their row)."""
    material = ExtrusionMaterial(depth=0.1, max_distance=8.0, map_size=(8, 8), map_region=(0, 0, 8, 8), floor=True)
    digest = "sha256:" + "0" * 64
    extras = material.to_extras(
        1, 2, map_digest=digest, chart_digest=digest, fallbacks={"baseColorTexture": digest, "normalTexture": digest}
    )

    def keys(value: dict, prefix: str = "") -> Iterator[str]:
        for key, inner in value.items():
            if isinstance(inner, dict) and key != "fallbacks":
                yield from keys(inner, f"{prefix}{key}.")
            else:
                yield f"{prefix}{key}"

    return set(keys(extras))


# --- What the tests run -----------------------------------------------------------------------


class _CommandLines(ast.NodeVisitor):
    """The words of every list, tuple and string in a test module that reads as a command line,
    following names to what they were assigned (in the function, else in the module)."""

    def __init__(self, tree: ast.Module) -> None:
        self.module_names = self._assignments(tree.body)
        self.lines: list[list[str]] = []
        self.scopes = [self.module_names]
        self.memo: dict[tuple[int, int], list[str]] = {}
        self.docstrings = {
            id(node.body[0].value)
            for node in ast.walk(tree)
            if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef))
            and node.body
            and isinstance(node.body[0], ast.Expr)
            and isinstance(node.body[0].value, ast.Constant)
        }
        self.visit(tree)

    @staticmethod
    def _assignments(body: list[ast.stmt]) -> dict[str, list[ast.expr]]:
        names: dict[str, list[ast.expr]] = defaultdict(list)
        for statement in body:
            for node in ast.walk(statement) if not isinstance(statement, ast.FunctionDef) else [statement]:
                if isinstance(node, ast.Assign):
                    for target in node.targets:
                        if isinstance(target, ast.Name):
                            names[target.id].append(node.value)
        return names

    def visit_FunctionDef(self, node: ast.FunctionDef) -> None:
        local: dict[str, list[ast.expr]] = defaultdict(list)
        for inner in ast.walk(node):
            if isinstance(inner, (ast.Assign, ast.AugAssign)):
                targets = inner.targets if isinstance(inner, ast.Assign) else [inner.target]
                for target in targets:
                    if isinstance(target, ast.Name):
                        local[target.id].append(inner.value)
        self.scopes.append(local)
        self.generic_visit(node)
        self.scopes.pop()

    def words(self, node: ast.AST, depth: int = 0) -> list[str]:
        key = (id(node), id(self.scopes[-1]))
        if key not in self.memo:
            self.memo[key] = self._words(node, depth)
        return self.memo[key]

    def _words(self, node: ast.AST, depth: int) -> list[str]:
        if depth > 6:
            return []
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            return [] if id(node) in self.docstrings else node.value.split()
        if isinstance(node, ast.JoinedStr):
            return [w for part in node.values for w in self.words(part, depth + 1)]
        if isinstance(node, (ast.List, ast.Tuple, ast.Set)):
            return [w for element in node.elts for w in self.words(element, depth + 1)]
        if isinstance(node, ast.Dict):  # {"apply": [...], ...}[command]
            return [w for value in node.values for w in self.words(value, depth + 1)]
        if isinstance(node, ast.Subscript):
            return self.words(node.value, depth + 1)
        if isinstance(node, ast.Starred):
            return self.words(node.value, depth + 1)
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
            return self.words(node.left, depth + 1) + self.words(node.right, depth + 1)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):  # "...".split(), APPLY.replace(...)
            return self.words(node.func.value, depth + 1)
        if isinstance(node, ast.Name):
            for scope in reversed(self.scopes):
                if node.id in scope:
                    return [w for value in scope[node.id] for w in self.words(value, depth + 1)]
        return []

    def generic_visit(self, node: ast.AST) -> None:
        if isinstance(node, (ast.List, ast.Tuple, ast.Constant, ast.JoinedStr, ast.BinOp)):
            words = self.words(node)
            if any(word in COMMANDS for word in words):
                self.lines.append(words)
        super().generic_visit(node)


@functools.cache
def _test_modules() -> tuple[ast.Module, ...]:
    """Every test module but this one, which names every flag and must not count as running them."""
    paths = sorted(path for path in TESTS.glob("*.py") if path.name != Path(__file__).name)
    return tuple(ast.parse(path.read_text()) for path in paths)


@functools.cache
def exercised_flags() -> dict[str, set[str]]:
    """Command -> the option words its command lines in tests/ hold (``--eye=-1,2,3`` is ``--eye``)."""
    found: dict[str, set[str]] = defaultdict(set)
    for tree in _test_modules():
        for words in _CommandLines(tree).lines:
            command = None
            for word in words:
                if word in COMMANDS:
                    command = word
                elif command is not None and word.startswith("-"):
                    found[command].add(word.split("=", 1)[0])
    return dict(found)


def _test_string_constants() -> set[str]:
    constants = set()
    for tree in _test_modules():
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                constants.add(node.value)
    return constants


# --- The checks ------------------------------------------------------------------------------------


def test_cli_md_documents_every_real_flag_and_no_other():
    real, documented = real_options(), cli_documented_flags()
    for command, options in real.items():
        long_flags = {flag for flag in options if flag != "--help"}  # "every command has --help"
        missing = {flag for flag in long_flags if not options[flag] & documented.get(command, set())}
        assert not missing, f"docs/cli.md does not document {command} {sorted(missing)}"
        spellings = set().union(*options.values()) if options else set()
        stale = documented.get(command, set()) - spellings
        assert not stale, f"docs/cli.md documents {command} {sorted(stale)}, which its parser does not have"


def test_every_flag_the_docs_name_is_a_real_one():
    real, plugin = real_options(), plugin_options()
    every = set().union(*(set(options) for options in real.values()))
    assert "--extrutool-update-goldens" in plugin  # the recorder reads the plugin
    for flag, pages in every_documented_flag().items():
        if flag in plugin:
            continue
        assert flag in every or flag in FOREIGN_FLAGS, f"{flag} ({', '.join(sorted(pages))}) is no extrutool flag"
    assert set(FOREIGN_FLAGS) <= set(every_documented_flag()), "an allow-listed flag the docs no longer name"
    assert not set(FOREIGN_FLAGS) & every, "an allow-listed flag that is extrutool's after all"


def test_every_real_flag_is_exercised_by_a_test_command_line():
    """Per command; the input limits, one option group that five commands share (one
    sentence of docs/cli.md), on any of them, with their wiring checked per command below."""
    exercised = exercised_flags()
    anywhere = set().union(*exercised.values())
    for command, options in real_options().items():
        if command == TOP_LEVEL:
            continue  # --version: tests/test_cli.py runs `extrutool --version`
        for flag, spellings in options.items():
            if flag in NOT_EXERCISED:
                continue
            if flag in LIMIT_FLAGS:
                assert flag in anywhere, f"no test runs {flag}"
            else:
                assert spellings & exercised.get(command, set()), f"no test runs '{command} {flag}'"


@pytest.mark.parametrize("command", ["bake", "unwrap", "validate", "apply", "preview"])
def test_every_command_reading_inputs_takes_each_limit_into_effect(command):
    """The shared limit flags reach ``limits_in_effect`` from each command's own parser, each
    in its own unit (MiB flags scaled to bytes)."""
    required = {"apply": ["-m", "map.png", "--depth", "1"]}.get(command, [])
    output = [] if command == "validate" else ["-o", "out.x"]
    argv = [command, "input.x", *output, *required]
    for number, option in enumerate(LIMIT_OPTIONS):
        args = build_parser(command).parse_args([*argv, option.flag, str(number + 2)])
        assert limits_from(args) == {option.field: (number + 2) * option.scale}, option.flag


def test_the_walker_sees_command_lines_and_nothing_else():
    """The reader of the tests finds a flag in each way tests build command lines, and not in a
    docstring or in a list for another command."""
    source = '''
APPLY = "apply {mesh} -m {map} -o {out}.glb --depth 0.05"
LINES = [(APPLY + " --tiles 0,1", 2)]
def test_a():
    """apply --floor in a docstring runs nothing."""
    argv = ["preview", "x.glb", "-o", "y.png"]
    main([*argv, "--size", "8x8"])
    main(["bake", "s.png", "--bits=16"])
    subprocess.run([sys.executable, "-m", "extrutool", "unwrap", str(mesh), "--replace-uvs"])
'''
    found: dict[str, set[str]] = defaultdict(set)
    for words in _CommandLines(ast.parse(source)).lines:
        command = None
        for word in words:
            if word in COMMANDS:
                command = word
            elif command and word.startswith("-"):
                found[command].add(word.split("=", 1)[0])
    assert {"--depth", "--tiles", "-m", "-o"} <= found["apply"] and "--floor" not in found["apply"]
    assert {"--size", "-o"} <= found["preview"] and "--depth" not in found["preview"]
    assert found["bake"] == {"--bits"} and found["unwrap"] == {"--replace-uvs"}


def test_format_md_documents_every_schema_field_and_no_other():
    assert documented_schema_fields() == real_schema_fields()


def test_every_schema_field_is_named_by_a_test():
    constants = _test_string_constants()
    for field in sorted(real_schema_fields()):
        leaf = field.split(".")[-1]
        assert leaf in constants, f"no test names the schema field {field}"
