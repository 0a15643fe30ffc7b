"""The scenario numbers the docs quote: every marked number equals docs/scenario_values.json at its
decimals, and the scenarios still give those values within the stated tolerance (``ephc docs``)."""

import json
import math
import pathlib

import pytest
from ephc import docs_values

ROOT = pathlib.Path(__file__).resolve().parents[1]
STORED = json.loads((ROOT / docs_values.VALUES_FILE).read_text())["sources"]
PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]


def test_every_marked_number_is_the_stored_value_at_its_decimals():
    seen = 0
    for page in PAGES:
        text = page.read_text()
        for number, source, key in docs_values.marked_values(text):
            assert source in STORED, f"{page.name}: marker of unknown source {source!r}"
            assert key in STORED[source]["values"], f"{page.name}: {source}:{key} is not in the JSON"
            value = STORED[source]["values"][key]
            assert number == docs_values._format(value, number), (
                f"{page.name}: {source}:{key} reads {number}, the JSON says {value!r}: run `ephc docs`"
            )
            seen += 1
        assert docs_values.rewrite(text, STORED, where=page.name) == text
    assert seen >= 40  # the elbow's results table and the occupant's results and acceptance text


def test_rewrite_keeps_decimals_sign_and_unmarked_text():
    values = {"s": {"values": {"a": 171.04, "b": 0.0021, "c": -0.04, "d": 2.0}}}
    text = "t 170.9<!-- =s:a --> ms, +0.004<!-- =s:b --> deg, -0.1<!-- =s:c -->, 7<!-- =s:d -->, 12.5 left"
    assert docs_values.rewrite(text, values) == (
        "t 171.0<!-- =s:a --> ms, +0.002<!-- =s:b --> deg, 0.0<!-- =s:c -->, 2<!-- =s:d -->, 12.5 left"
    )
    with pytest.raises(KeyError, match="marker s:e names no value"):
        docs_values.rewrite("1.0<!-- =s:e -->", values)
    assert docs_values.rewrite("1.0<!-- =other:e -->", values) == "1.0<!-- =other:e -->"


def test_compare_reports_what_moved_beyond_its_tolerance():
    stored = {"s": {"tolerance": {"abs": 0.5, "rel": 0.0}, "values": {"a": 10.0, "b": 1.0, "gone": 3.0}}}
    fresh = {"s": {"values": {"a": 10.4, "b": 1.6, "new": 2.0}}}
    assert docs_values.compare(stored, fresh) == [
        "s:b = 1.6, documented 1 (tolerance 0.5)",
        f"s:new = 2 is not in {docs_values.VALUES_FILE}",
        "s:gone is documented but no longer computed",
    ]


def _check(source):
    fresh = docs_values.compute([source])[source]["values"]
    tolerance = STORED[source]["tolerance"]
    for key, value in STORED[source]["values"].items():
        limit = tolerance["abs"] + tolerance["rel"] * abs(value)
        assert key in fresh
        assert (math.isnan(value) and math.isnan(fresh[key])) or abs(fresh[key] - value) <= limit, (
            f"{source}:{key} is now {fresh[key]:.6g}, documented {value:.6g}: run `ephc docs`"
        )


def test_the_elbow_flexion_still_gives_the_documented_values():
    _check("elbow")


@pytest.mark.slow
def test_the_occupant_manoeuvres_still_give_the_documented_values():
    _check("occupant")


def test_tables_blocks_read_replace_and_compare():
    text = "intro\n<!-- t:begin -->\n| run | a |\n|---|---|\n| x | 1.0 |\n<!-- t:end -->\ntail\n"
    assert docs_values.read_block(text, "t") == "| run | a |\n|---|---|\n| x | 1.0 |\n"
    new = docs_values.replace_block(text, "t", "| run | a |\n|---|---|\n| x | 2.5 |\n")
    assert new == text.replace("| x | 1.0 |", "| x | 2.5 |")
    with pytest.raises(ValueError, match=r"p.md: markers <!-- u:begin --> ... <!-- u:end --> not found"):
        docs_values.read_block(text, "u", where="p.md")
    documented = "| run | dt | a |\n|---|---|---|\n| braking active | 0.5 | 88.8 |\n| lane | 1 | -52.3 |\n"
    assert docs_values.compare_tables(documented, documented.replace("88.8", "89.2"), 0.5) == []
    assert docs_values.compare_tables(documented, documented.replace("-52.3", "-51.5"), 0.5, name="T") == [
        "T: lane: -51.5, documented -52.3 (tolerance 0.5)"
    ]
    assert docs_values.compare_tables(documented, documented.replace("| lane |", "| lane change |"), 0.5) == [
        "table: the text differs from line 4 on (rows, columns or labels changed)"
    ]


def test_docs_runs_the_nbdl_tables_by_default_and_the_dt_study_with_all():
    import argparse

    parser = argparse.ArgumentParser()
    docs_values.add_arguments(parser)
    nbdl_tables = ["nbdl-ratings", "nbdl-ratings-two-pivot"]
    assert docs_values._selected(parser.parse_args([])) == (list(docs_values.SOURCES), nbdl_tables)
    assert docs_values._selected(parser.parse_args(["--all"]))[1] == nbdl_tables + ["occupant-dt"]
    assert docs_values._selected(parser.parse_args(["--sources", "occupant-dt,elbow"])) == (["elbow"], ["occupant-dt"])
    with pytest.raises(ValueError, match=r"--sources 'nbdl' is unknown: must be one of 'elbow', 'occupant', "):
        docs_values._selected(parser.parse_args(["--sources", "nbdl"]))
    for page, marker, *_ in docs_values.TABLES.values():  # every table's page holds its markers
        docs_values.read_block((ROOT / page).read_text(), marker, where=page)


def test_the_dt_study_rows_at_the_default_step_are_the_stored_default_runs():
    """The cheap part of the time-step table (the full table is ``ephc docs --all``, ~12 s CPU): its rows
    at dt = 0.5 ms (the default) quote the default runs, whose values docs/scenario_values.json holds
    (and test_the_occupant_manoeuvres_still_give_the_documented_values checks against fresh runs)."""
    page, marker, *_ = docs_values.TABLES["occupant-dt"]
    block = docs_values.read_block((ROOT / page).read_text(), marker)
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in block.splitlines()[2:]]
    assert len(rows) == 2 * 2 * len(docs_values.DT_STUDY_STEPS)
    values = STORED["occupant"]["values"]
    checked = 0
    for run, dt, *cells in rows:
        if float(dt) != 0.5:
            continue
        name, label = run.split()
        for key, cell in zip(docs_values.DT_STUDY_COLUMNS, cells):
            assert abs(float(cell) - values[f"{name}.{label}.{key}"]) <= 0.05 + 1e-9, (run, key, cell)
            checked += 1
    assert checked == 4 * len(docs_values.DT_STUDY_COLUMNS)
