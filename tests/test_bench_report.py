"""bench render's reading of its own rows: which comparisons it makes at equal accuracy, and how it
explains the ones where extrusion mapping is under 3x faster. Pure functions over made-up rows (no GL)."""

from dataclasses import replace

from extrutool.bench.render_bench import IOU_EQUAL, Row, _equal_accuracy, _misses, _targets


def _row(scene: str, technique: str, steps: int, ms: float, iou: float, one_read: float = 2.0) -> Row:
    return Row("1024x768", 512, scene, 30.0, technique, steps, ms, 1.0, iou, 0.0, None, 1.0, one_read)


def _rows() -> list[Row]:
    good, poor = IOU_EQUAL + 0.002, IOU_EQUAL - 0.01
    rows = []
    # "fixed": extrusion mapping's frame hardly changes with its budget, and even its 4-step frame is
    # over a third of relief mapping's: no budget gives 3x.
    rows += [_row("fixed", "extrusion", 4, 7.5, poor, 2.0), _row("fixed", "extrusion", 16, 8.0, good, 6.0)]
    rows += [_row("fixed", "relief", 8, 15.0, good, 3.5), _row("fixed", "pom", 8, 30.0, good, 3.0)]
    # "steps": extrusion mapping needs 30 steps; its 8-step frame would have been 3x faster.
    rows += [_row("steps", "extrusion", 8, 4.6, poor), _row("steps", "extrusion", 30, 6.0, good)]
    rows += [_row("steps", "relief", 64, 16.0, good)]
    # Cone stepping never reaches the accuracy anywhere; relaxed cone is not measured at all.
    rows += [_row(scene, "cone", 64, 50.0, poor, 3.0) for scene in ("fixed", "steps")]
    # "ours-never": extrusion mapping does not reach it either: the scene is skipped.
    rows += [_row("ours-never", "extrusion", 64, 5.0, poor), _row("ours-never", "relief", 64, 20.0, good)]
    return rows


def test_equal_accuracy_pairs_each_technique_at_its_fastest_good_frame():
    comparisons, never, skipped = _equal_accuracy(_rows())
    pairs = {(c.ours.shape, c.theirs.technique): c for c in comparisons}
    assert set(pairs) == {("fixed", "relief"), ("fixed", "pom"), ("steps", "relief")}
    # Cone and relaxed cone in both scenes extrusion mapping reaches it in, and POM in "steps", which
    # has no POM rows: a technique that was not measured has not reached it either.
    assert never == 5
    assert skipped == 1
    fixed = pairs["fixed", "relief"]
    assert (fixed.ours.steps, fixed.cheapest_ours.steps) == (16, 4)
    # Pooled over the scene's rows, every technique's: the median of 2, 6, 3.5, 3 and 3 (of extrusion
    # mapping's alone it would be 4).
    assert fixed.one_read_ms == 3.0
    assert fixed.ratio == 15.0 / 8.0 and not fixed.fastest_under_a_third
    assert pairs["fixed", "pom"].ratio == 30.0 / 8.0
    steps = pairs["steps", "relief"]
    assert steps.ratio == 16.0 / 6.0 and steps.fastest_under_a_third


def test_misses_lists_only_the_comparisons_under_3x_and_says_what_stands_in_the_way():
    comparisons, _, _ = _equal_accuracy(_rows())
    text = "\n".join(_misses(comparisons))
    table = [line for line in text.splitlines() if line.startswith("| 1024x768")]
    assert len(table) == 2  # pom in "fixed" is 3.75x: met, not listed
    assert "2 comparisons. In 1 of them even extrusion mapping's fastest frame" in text
    assert "In 1 the budget decides" in text
    assert "In 0 the other's frame is within 10% of 3x" in text
    fixed_row = next(line for line in table if "| fixed 512² |" in line)
    assert "| relief (8) | 15.00 | 16 | 8.00 | 1.88x | 7.50 (4, 0.9850) | 2.00x |" in fixed_row
    assert fixed_row.endswith("| 3.00 | 1.67 |")  # 15 ms / 3 = 5 ms = 1.67 one-read frames of 3 ms
    steps_row = next(line for line in table if "| steps 512² |" in line)
    assert "| relief (64) | 16.00 | 30 | 6.00 | 2.67x | 4.60 (8, 0.9850) | 3.48x | 2.00 | 2.67 |" in steps_row


def test_misses_says_when_no_miss_is_the_budgets_and_when_noise_decides():
    rows = [r for r in _rows() if r.shape != "steps"]
    # POM in "fixed" brought to 2.8x extrusion mapping's fastest frame (7.5 ms): a miss, within 10% of 3x.
    rows = [replace(r, frame_ms=21.0) if (r.shape, r.technique) == ("fixed", "pom") else r for r in rows]
    text = "\n".join(_misses(_equal_accuracy(rows)[0]))
    assert "2 comparisons. In 2 of them" in text
    assert "None is decided by the budget." in text
    assert "In 1 the other's frame is within 10% of 3x" in text


def test_misses_without_a_one_read_frame_leaves_its_columns_empty():
    rows = [replace(r, one_read_ms=None) for r in _rows()]
    comparisons, _, _ = _equal_accuracy(rows)
    assert all(c.one_read_ms is None for c in comparisons)
    table = [line for line in _misses(comparisons) if line.startswith("| 1024x768")]
    assert table and all(line.endswith("| – | – |") for line in table)


def test_misses_is_empty_where_every_comparison_is_met():
    rows = [r for r in _rows() if r.shape != "fixed" or r.technique != "relief"]
    rows = [r for r in rows if r.shape != "steps"]
    comparisons, _, _ = _equal_accuracy(rows)
    assert comparisons and all(c.ratio >= 3.0 for c in comparisons)
    assert _misses(comparisons) == []
    verdicts = _targets(rows, _equal_accuracy(rows), quick=False, seconds=1.0, interrupted=False)
    equal_accuracy = next(line for line in verdicts if line.startswith("- At equal accuracy"))
    assert "**met**" in equal_accuracy
