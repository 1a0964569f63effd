"""``extrutool bench startup``: what a command costs before it does any work, and what
``extrutool validate`` adds to the Khronos validator it runs.

Every figure is a whole process, timed from spawn to exit: the bare interpreter,
``import extrutool``, ``--help`` through ``python -m extrutool`` and through the console script,
node by itself, node loading gltf-validator, node validating a small asset exactly as
``extrutool validate`` runs it, extrutool's schema check of it by itself (validate's other half,
which it runs while node does), and ``extrutool validate`` on that asset. Commands are timed
round-robin, the order shuffled each round, so the machine's drift spreads over all of them; a
target compares two commands by the median of their per-round differences, so drift cancels.
Peak resident memory comes from one further run of each, forked by a small helper interpreter:
a child spawned from this process would count this process's own memory (Linux carries the
high-water mark of the memory a child starts in across its exec). When a target is missed,
``-X importtime`` of the slow command says what its imports cost.
"""

from __future__ import annotations

import json
import os
import platform
import random
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from extrutool.core.fileio import write_bytes_atomic

#: ``extrutool --help`` within this many seconds of the bare interpreter's start.
HELP_TARGET_S = 0.15
#: ``extrutool validate`` of a small asset within this many seconds of the validator's own run.
VALIDATE_TARGET_S = 0.5

ROUNDS, QUICK_ROUNDS = 15, 5
#: Largest imports listed under a missed target.
TOP_IMPORTS = 10

#: What the report calls each measured command, in the order it lists them.
LABELS = {
    "python": "`python -c pass` (the bare interpreter)",
    "import": '`python -c "import extrutool"`',
    "help": "`python -m extrutool --help`",
    "help-script": "`extrutool --help` (console script)",
    "node": "`node -e ''` (bare node)",
    "node-require": "node loading gltf-validator (`require`)",
    "node-validate": "node validating the asset (`gltf_validator.cjs`, as `extrutool validate` runs it)",
    "schema": "extrutool's schema check by itself (`python -c` running `schema_check`, no node)",
    "validate": "`python -m extrutool validate small.glb`",
}

#: The baseline the validate target is measured against, said exactly (the report repeats it).
VALIDATE_BASELINE = (
    "node running extrutool/gltf/gltf_validator.cjs on the same file with the same NODE_PATH and limits, "
    "the command line `extrutool validate` itself spawns (node's start, loading gltf-validator, validating "
    "and printing the report)"
)


@dataclass(frozen=True)
class Timing:
    """One command's runs: median wall time, its middle half, and the largest peak RSS."""

    key: str
    label: str
    median_s: float
    low_s: float
    high_s: float
    peak_rss_mib: float | None
    runs: int


@dataclass(frozen=True)
class Target:
    """``command`` within ``limit_s`` of ``baseline``: ``excess_s`` is the median over rounds of
    the command's time minus the baseline's in the same round."""

    name: str
    command: str
    baseline: str
    limit_s: float
    excess_s: float
    command_s: float
    baseline_s: float

    @property
    def met(self) -> bool:
        return self.excess_s <= self.limit_s


@dataclass(frozen=True)
class ImportCost:
    """A module a command imported from outside extrutool (or at its top level), what imported
    it, and what it cost with everything it imported in turn."""

    name: str
    importer: str | None
    cumulative_s: float


@dataclass(frozen=True)
class Breakdown:
    """Where a slow command's time goes, from ``-X importtime``."""

    key: str
    imports_s: float  # every import beyond the bare interpreter's own
    extrutool_self_s: float  # extrutool's own modules, excluding what they import
    extrutool_modules: int
    largest: list[ImportCost] = field(default_factory=list)


def summarise(
    samples: Mapping[str, Sequence[float]], rss_mib: Mapping[str, float | None]
) -> tuple[list[Timing], list[Target]]:
    """Timings of each command and the targets, from per-round wall times (seconds, the same
    round at the same index in every list) and peak RSS. Targets whose commands were not run
    (no console script, no node) are left out."""
    timings = []
    for key in [key for key in LABELS if key in samples]:
        times = list(samples[key])
        quartiles = statistics.quantiles(times, n=4) if len(times) > 1 else [times[0]] * 3
        timings.append(
            Timing(key, LABELS[key], statistics.median(times), quartiles[0], quartiles[2], rss_mib.get(key), len(times))
        )
    targets = []
    goals = [
        ("help", "python", HELP_TARGET_S, "`extrutool --help` within {limit} s of the bare interpreter's start"),
        ("help-script", "python", HELP_TARGET_S, "the console script's `--help` within {limit} s of the same"),
        ("validate", "node-validate", VALIDATE_TARGET_S, "`extrutool validate` within {limit} s of the validator"),
    ]
    for key, base, limit, name in goals:
        if key not in samples or base not in samples:
            continue
        paired = [mine - theirs for mine, theirs in zip(samples[key], samples[base], strict=True)]
        targets.append(
            Target(
                name.format(limit=f"{limit:g}"),
                key,
                base,
                limit,
                statistics.median(paired),
                statistics.median(samples[key]),
                statistics.median(samples[base]),
            )
        )
    return timings, targets


def import_costs(importtime: str, bare: str, key: str = "") -> Breakdown:
    """Read ``-X importtime`` output (``importtime``) against the bare interpreter's (``bare``):
    the total of imports the bare interpreter does not do, extrutool's own share, and the
    largest modules imported from outside extrutool, each with the module that imported it."""
    entries = _importtime_entries(importtime)
    baseline = {name for name, level, _, _ in _importtime_entries(bare) if level == 0}
    # importtime prints a module after everything it imported, one level deeper: walking the lines
    # backwards, a module's importer is the nearest earlier-walked entry one level up.
    importer: list[str | None] = [None] * len(entries)
    stack: list[tuple[int, str]] = []
    for index in range(len(entries) - 1, -1, -1):
        name, level, _, _ = entries[index]
        while stack and stack[-1][0] >= level:
            stack.pop()
        importer[index] = stack[-1][1] if stack else None
        stack.append((level, name))

    def ours(module: str | None) -> bool:
        return module is not None and module.split(".")[0] == "extrutool"

    total = sum(cumulative for name, level, _, cumulative in entries if level == 0 and name not in baseline)
    mine = [(name, own) for name, _, own, _ in entries if ours(name)]
    largest = [
        ImportCost(name, importer[index], cumulative)
        for index, (name, _, _, cumulative) in enumerate(entries)
        if not ours(name) and ((importer[index] is None and name not in baseline) or ours(importer[index]))
    ]
    largest.sort(key=lambda cost: -cost.cumulative_s)
    return Breakdown(key, total, sum(own for _, own in mine), len(mine), largest[:TOP_IMPORTS])


def _importtime_entries(text: str) -> list[tuple[str, int, float, float]]:
    """(module, nesting level, self seconds, cumulative seconds) per ``import time:`` line."""
    entries = []
    for line in text.splitlines():
        if not line.startswith("import time:"):
            continue
        parts = line[len("import time:") :].split("|")
        if len(parts) != 3 or not parts[0].strip().isdigit():
            continue  # the header line
        raw = parts[2].rstrip()
        level = (len(raw) - len(raw.lstrip()) - 1) // 2
        entries.append((raw.strip(), level, int(parts[0]) / 1e6, int(parts[1]) / 1e6))
    return entries


def report_markdown(
    timings: Sequence[Timing],
    targets: Sequence[Target],
    breakdowns: Mapping[str, Breakdown],
    machine: Mapping[str, object],
    *,
    rounds: int,
    quick: bool,
    seconds: float,
) -> str:
    """The report: targets with their verdicts and figures, every command's times, and for each
    missed target what its command's time goes to."""
    by = {timing.key: timing for timing in timings}
    lines = [
        "# Start-up benchmark",
        "",
        "Written by `extrutool bench startup" + (" --quick" if quick else "") + "`; rerun it to refresh. "
        f"Machine: {machine.get('processor')}, {machine.get('cores')} cores, load average {machine.get('load')} "
        f"at the start; Python {machine.get('python')}, node {machine.get('node') or '(none)'}; total {seconds:.0f} s.",
        "",
        f"Each command ran once untimed, then {rounds} times, once per round in an order shuffled each round; "
        "times are whole processes, spawn to exit, output discarded. A target's figure is the median over rounds "
        "of the command's time minus its baseline's in the same round. Peak RSS is from one more run of each, "
        "forked by a small helper interpreter (its own few MiB are the floor); a command that waits for another "
        "process (validate for node) shows the larger of the two.",
        "",
        "## Targets",
        "",
    ]
    for target in targets:
        lines.append(
            f"- {target.name}: **{'met' if target.met else 'missed'}**, {target.excess_s:+.3f} s "
            f"({LABELS[target.command]} {target.command_s:.3f} s against {LABELS[target.baseline]} "
            f"{target.baseline_s:.3f} s)."
        )
    if any(target.command == "validate" for target in targets):
        lines.append(f"- The validate target's baseline is {VALIDATE_BASELINE}.")
    if not any(target.command == "validate" for target in targets):
        lines.append("- `extrutool validate`: not measured (node or the npm package gltf-validator is missing).")
    if "help" in by and by["help"].peak_rss_mib is not None:
        lines.append(f"- Peak RSS of `python -m extrutool --help`: {by['help'].peak_rss_mib:.1f} MiB.")
    lines += [
        "",
        "## Times",
        "",
        "| command | median s | 25th-75th percentile s | peak RSS MiB | runs |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for timing in timings:
        rss = "–" if timing.peak_rss_mib is None else f"{timing.peak_rss_mib:.1f}"
        lines.append(
            f"| {timing.label} | {timing.median_s:.3f} | {timing.low_s:.3f}-{timing.high_s:.3f} | {rss} "
            f"| {timing.runs} |"
        )
    missed = [target for target in targets if not target.met and target.command in breakdowns]
    if missed:
        lines += ["", "## Where the time goes", ""]
    for target in missed:
        cost = breakdowns[target.command]
        lines += [
            f"### {LABELS[target.command]}",
            "",
            f"It takes {target.excess_s:.3f} s more than {LABELS[target.baseline]}. Under `-X importtime` (which "
            f"slows imports a little) its imports beyond the bare interpreter's own take {cost.imports_s:.3f} s; "
            f"extrutool's own {cost.extrutool_modules} modules, without what they import, "
            f"{cost.extrutool_self_s:.3f} s.",
        ]
        if target.command == "validate" and {"python", "schema"} <= by.keys():
            node, schema = by[target.baseline].median_s, by["schema"].median_s
            lines.append(
                f"Its two halves by themselves: {LABELS[target.baseline]} {node:.3f} s, and "
                f"{LABELS['schema']} {schema:.3f} s, the interpreter's start ({by['python'].median_s:.3f} s) "
                f"included. `extrutool validate` starts node before it imports numpy or pygltflib and runs the "
                f"check while node runs: with a core free for each it takes about the longer of its own start "
                f"plus node's run and the check, {max(node + by['python'].median_s, schema):.3f} s here; one after "
                f"the other they take {node + schema:.3f} s; it took {target.command_s:.3f} s."
            )
        lines += [
            "",
            f"The {len(cost.largest)} largest modules it imports from outside extrutool, each with all it imports:",
            "",
            "| module | imported by | cumulative ms |",
            "| --- | --- | ---: |",
        ]
        lines += [
            f"| {entry.name} | {entry.importer or '(top level)'} | {entry.cumulative_s * 1e3:.0f} |"
            for entry in cost.largest
        ]
        lines.append("")
    lines.append("")
    return "\n".join(lines)


def _spawn(argv: Sequence[str], env: Mapping[str, str]) -> tuple[float, int]:
    """Run ``argv`` to its end with its output discarded: (wall seconds, exit status)."""
    if not hasattr(os, "posix_spawn"):
        started = time.perf_counter()
        done = subprocess.run(argv, env=dict(env), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
        return time.perf_counter() - started, done.returncode
    # posix_spawn, not subprocess: less of this process's own work between the clock's two reads.
    quiet = [(os.POSIX_SPAWN_OPEN, 0, os.devnull, os.O_RDONLY, 0)]
    quiet += [(os.POSIX_SPAWN_OPEN, fd, os.devnull, os.O_WRONLY, 0) for fd in (1, 2)]
    started = time.perf_counter()
    pid = os.posix_spawn(argv[0], list(argv), dict(env), file_actions=quiet)
    _, status = os.waitpid(pid, 0)
    return time.perf_counter() - started, os.waitstatus_to_exitcode(status)


#: Forks and runs a command, then prints its peak RSS (ru_maxrss) and exit status. Run with -S
#: (no site): its own few MiB are the floor under every figure, not this process's hundreds.
_RSS_HELPER = """
import os, sys
pid = os.fork()
if pid == 0:
    try:
        null = os.open(os.devnull, os.O_RDWR)
        os.dup2(null, 0)
        os.dup2(null, 1)
        os.execv(sys.argv[1], sys.argv[1:])
    finally:
        os._exit(127)
_, status, usage = os.wait4(pid, 0)
print(usage.ru_maxrss, os.waitstatus_to_exitcode(status))
"""


def _peak_rss_mib(argv: Sequence[str], env: Mapping[str, str]) -> float | None:
    """The command's peak resident set in MiB (the largest of it and the processes it waited for),
    or None where there is no fork and wait4."""
    if not hasattr(os, "fork") or not hasattr(os, "wait4"):
        return None
    done = subprocess.run(
        [sys.executable, "-S", "-c", _RSS_HELPER, *argv], env=dict(env), capture_output=True, text=True, check=False
    )
    words = done.stdout.split()
    if done.returncode != 0 or len(words) != 2 or words[1] != "0":
        return None
    unit = 1 if sys.platform == "darwin" else 1024  # ru_maxrss: bytes on macOS, KiB on Linux
    return int(words[0]) * unit / 2**20


def _commands(asset: Path) -> dict[str, tuple[list[str], dict[str, str]]]:
    """Each command to time with its environment; node's only when node and gltf-validator are here."""
    from extrutool.gltf.validate import VALIDATOR_PACKAGE, ValidatorUnavailable, find_node_modules, validator_invocation

    env = dict(os.environ)
    python = sys.executable
    commands = {
        "python": ([python, "-c", "pass"], env),
        "import": ([python, "-c", "import extrutool"], env),
        "help": ([python, "-m", "extrutool", "--help"], env),
    }
    script = next((p for p in (Path(python).with_name(n) for n in ("extrutool", "extrutool.exe")) if p.is_file()), None)
    if script is not None:
        commands["help-script"] = ([str(script), "--help"], env)
    try:
        validator, validator_env = validator_invocation([asset])
    except ValidatorUnavailable:
        return commands
    package = find_node_modules() / VALIDATOR_PACKAGE  # found: validator_invocation needs it
    commands["node"] = ([validator[0], "-e", ""], env)
    commands["node-require"] = ([validator[0], "-e", f"require({json.dumps(str(package))})"], env)
    commands["node-validate"] = (validator, validator_env)
    # validate's other half, in a fresh interpreter of its own: what validate runs beside node.
    check = "import sys; from extrutool.gltf.validate import schema_check; schema_check(sys.argv[1])"
    commands["schema"] = ([python, "-c", check, str(asset)], env)
    commands["validate"] = ([python, "-m", "extrutool", "validate", str(asset)], env)
    return commands


def _small_asset(folder: Path) -> Path:
    """A quad with a 64 x 64 disk's extrusion map, written by the library as a user would."""
    import numpy as np

    from extrutool.baking.bake import bake
    from extrutool.demo import builtin
    from extrutool.extrude.apply import apply, save_asset

    rows, columns = np.mgrid[0:64, 0:64]
    mask = (rows - 31.5) ** 2 + (columns - 31.5) ** 2 < 20.0**2
    return save_asset(apply(builtin.quad(), bake(mask), depth=0.05), folder / "small.glb")


def _importtime(argv: Sequence[str], env: Mapping[str, str]) -> str:
    done = subprocess.run(
        [argv[0], "-X", "importtime", *argv[1:]], env=dict(env), capture_output=True, text=True, check=False
    )
    return done.stderr


def run(out_dir: str | os.PathLike[str] = "docs", *, quick: bool = False, log: Callable[[str], None] = print) -> Path:
    """Time the start-up commands and write ``bench-startup.md`` and ``bench-startup.json`` into ``out_dir``."""
    started = time.perf_counter()
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    rounds = QUICK_ROUNDS if quick else ROUNDS
    machine = machine_facts()
    with tempfile.TemporaryDirectory(prefix="extrutool-bench-") as scratch:
        asset = _small_asset(Path(scratch))
        commands = _commands(asset)

        # As the JSON shows them: without this machine's paths (interpreter, scratch folder,
        # checkout): the program by name, and files by their place in the package or node_modules.
        def portable(word: str, first: bool) -> str:
            if word == str(asset):
                return "small.glb"
            if first:
                return Path(word).name
            return re.sub(r"[^\s\"']*/(?=(node_modules|extrutool)/)", "", word)

        shown = {
            key: " ".join(portable(word, n == 0) for n, word in enumerate(argv)) for key, (argv, _) in commands.items()
        }
        for argv, env in commands.values():  # warm-up: file caches, bytecode; and each must work
            done = subprocess.run(argv, env=env, capture_output=True, text=True, check=False)
            if done.returncode != 0:
                detail = (done.stderr.strip().splitlines() or ["no message"])[-1][:300]
                raise RuntimeError(f"bench startup: {' '.join(argv)} failed (exit {done.returncode}): {detail}")
        samples: dict[str, list[float]] = {key: [] for key in commands}
        order = random.Random(20240601)
        for number in range(rounds):
            for key in order.sample(list(commands), len(commands)):
                seconds, status = _spawn(*commands[key])
                if status != 0:
                    raise RuntimeError(f"bench startup: {' '.join(commands[key][0])} failed (exit {status})")
                samples[key].append(seconds)
            log(f"bench startup: round {number + 1} of {rounds}")
        rss = {key: _peak_rss_mib(*command) for key, command in commands.items()}
        timings, targets = summarise(samples, rss)
        breakdowns = {}
        missed = {target.command for target in targets if not target.met}
        if missed:
            bare = _importtime(*commands["python"])
            for key in missed:
                breakdowns[key] = import_costs(_importtime(*commands[key]), bare, key)
    seconds = time.perf_counter() - started
    text = report_markdown(timings, targets, breakdowns, machine, rounds=rounds, quick=quick, seconds=seconds)
    report_path = folder / "bench-startup.md"
    write_bytes_atomic(report_path, text.encode("utf-8"))
    data = {
        "machine": machine,
        "rounds": rounds,
        "quick": quick,
        "commands": shown,
        "timings": [asdict(timing) for timing in timings],
        "targets": [{**asdict(target), "met": target.met} for target in targets],
        "validate_baseline": VALIDATE_BASELINE,
        "breakdowns": {key: asdict(breakdown) for key, breakdown in breakdowns.items()},
        "samples": samples,
    }
    write_bytes_atomic(folder / "bench-startup.json", json.dumps(data, indent=1).encode("utf-8"))
    for target in targets:
        log(f"bench startup: {target.name}: {'met' if target.met else 'missed'} ({target.excess_s:+.3f} s)")
    return report_path


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else "docs", quick="--quick" in sys.argv)


def machine_facts() -> dict[str, object]:
    """The machine a report was measured on: processor, cores, load, Python, node."""
    node = shutil.which("node")
    if node is not None:
        node = subprocess.run([node, "--version"], capture_output=True, text=True, check=False).stdout.strip()
    load = " ".join(f"{value:.2f}" for value in os.getloadavg()) if hasattr(os, "getloadavg") else "?"
    return {
        "processor": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "load": load,
        "python": platform.python_version(),
        "node": node or None,
        "platform": platform.platform(),
    }
