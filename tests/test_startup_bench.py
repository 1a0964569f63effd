"""bench startup's reading of its own figures: the verdicts, their figures, and where a missed
target's time goes. Pure functions over made-up timings (nothing is run).

No ``quick=True`` run here: even quick, it spawns eight commands six times each plus a bake, about
20 s on a 2-core machine (``python -c "from extrutool.bench import startup_bench;
startup_bench.run('docs', quick=True)"`` does it by hand).
"""

from __future__ import annotations

from extrutool.bench.startup_bench import ImportCost, import_costs, report_markdown, summarise

MACHINE = {"processor": "x86_64", "cores": 2, "load": "0.10 0.20 0.30", "python": "3.11.7", "node": "v20.0.0"}

BARE = """\
import time: self [us] | cumulative | imported package
import time:      2000 |       2000 | site
"""

#: A slow validate: numpy under the scene reader, OpenImageIO imported by a function at run time.
VALIDATE_IMPORTS = """\
import time: self [us] | cumulative | imported package
import time:      2000 |       2000 | site
import time:       500 |        500 |     numpy._core
import time:     90000 |      90500 |   numpy
import time:      1000 |      91500 | extrutool.gltf.scene
import time:       300 |        300 |   json
import time:      4000 |       4300 | extrutool.gltf.validate
import time:     30000 |      30000 | OpenImageIO
"""


def _samples(help_s: float, script_s: float, validate_s: float) -> dict[str, list[float]]:
    # Five rounds; the machine slows down in round 3, for every command alike.
    drift = [0.0, 0.0, 0.2, 0.0, 0.0]
    base = {"python": 0.05, "import": 0.06, "help": help_s, "help-script": script_s, "node": 0.1}
    base |= {"node-require": 0.3, "node-validate": 0.4, "schema": 0.7, "validate": validate_s}
    return {key: [value + extra for extra in drift] for key, value in base.items()}


def _report(samples: dict[str, list[float]], breakdowns=None) -> str:
    timings, targets = summarise(samples, {key: 12.5 for key in samples})
    return report_markdown(timings, targets, breakdowns or {}, MACHINE, rounds=5, quick=True, seconds=10.0)


def test_met_targets_are_reported_met_with_their_figures():
    text = _report(_samples(help_s=0.15, script_s=0.17, validate_s=0.85))
    assert (
        "- `extrutool --help` within 0.15 s of the bare interpreter's start: **met**, +0.100 s "
        "(`python -m extrutool --help` 0.150 s against `python -c pass` (the bare interpreter) 0.050 s)." in text
    )
    assert "- the console script's `--help` within 0.15 s of the same: **met**, +0.120 s" in text
    assert "- `extrutool validate` within 0.5 s of the validator: **met**, +0.450 s" in text
    assert (
        "0.850 s against node validating the asset (`gltf_validator.cjs`, as `extrutool validate` runs it) 0.400 s"
        in text
    )
    assert "The validate target's baseline is node running extrutool/gltf/gltf_validator.cjs" in text
    assert "- Peak RSS of `python -m extrutool --help`: 12.5 MiB." in text
    assert "## Where the time goes" not in text  # nothing missed, nothing to explain


def test_missed_targets_say_what_the_time_goes_to():
    samples = _samples(help_s=0.25, script_s=0.19, validate_s=1.2)
    breakdowns = {"validate": import_costs(VALIDATE_IMPORTS, BARE, "validate")}
    text = _report(samples, breakdowns)
    assert "- `extrutool --help` within 0.15 s of the bare interpreter's start: **missed**, +0.200 s" in text
    assert "- the console script's `--help` within 0.15 s of the same: **met**, +0.140 s" in text
    assert "- `extrutool validate` within 0.5 s of the validator: **missed**, +0.800 s" in text
    section = text.split("## Where the time goes", 1)[1]
    # Only the misses that have a breakdown are explained (here validate's, not --help's).
    assert "### `python -m extrutool validate small.glb`" in section and "--help`\n" not in section
    assert "It takes 0.800 s more than node validating the asset" in section
    assert "imports beyond the bare interpreter's own take 0.126 s;" in section
    assert "extrutool's own 2 modules, without what they import, 0.005 s" in section
    # Its halves: node 0.4 s, the schema check 0.7 s; overlapped about max(0.05 + 0.4, 0.7), in turn 1.1 s.
    assert "about the longer of its own start plus node's run and the check, 0.700 s here" in section
    assert "one after the other they take 1.100 s; it took 1.200 s." in section
    assert "| numpy | extrutool.gltf.scene | 90 |" in section
    assert "| OpenImageIO | (top level) | 30 |" in section


def test_round_to_round_drift_cancels_in_the_targets():
    # Every command 0.2 s slower in the same round: the paired differences do not move.
    _, targets = summarise(_samples(help_s=0.15, script_s=0.17, validate_s=0.85), {})
    assert [round(target.excess_s, 6) for target in targets] == [0.1, 0.12, 0.45]


def test_without_node_or_console_script_their_rows_and_targets_are_left_out():
    samples = {key: values for key, values in _samples(0.15, 0.17, 0.85).items() if key in ("python", "import", "help")}
    timings, targets = summarise(samples, {})
    assert [t.key for t in timings] == ["python", "import", "help"]
    assert [t.command for t in targets] == ["help"]
    text = report_markdown(timings, targets, {}, MACHINE, rounds=5, quick=False, seconds=3.0)
    assert "- `extrutool validate`: not measured (node or the npm package gltf-validator is missing)." in text
    assert "| `python -m extrutool --help` | 0.150 | 0.150-0.250 | – | 5 |" in text


def test_import_costs_attribute_each_package_to_the_module_importing_it():
    cost = import_costs(VALIDATE_IMPORTS, BARE)
    # site is the bare interpreter's own; numpy._core is inside numpy, not a separate cost.
    assert round(cost.imports_s, 6) == 0.1258
    assert (cost.extrutool_modules, round(cost.extrutool_self_s, 6)) == (2, 0.005)
    assert cost.largest == [
        ImportCost("numpy", "extrutool.gltf.scene", 0.0905),
        ImportCost("OpenImageIO", None, 0.03),
        ImportCost("json", "extrutool.gltf.validate", 0.0003),
    ]
