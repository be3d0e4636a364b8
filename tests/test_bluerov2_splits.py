"""The reference controllers' table on the BlueROV2 task splits: a cell re-flown gives what the shipped
results hold, and the docs' table is the command's output."""

import json

import pytest

from studies import bluerov2_splits as study

RESULTS = study.OUT / "splits.json"


def _rows():
    if not RESULTS.is_file():
        pytest.fail("docs/results/bluerov2_splits/splits.json is missing (python -m studies.bluerov2_splits)")
    return json.loads(RESULTS.read_text())["rows"]


@pytest.mark.parametrize("job", [("bioinspired_observer_0_16", "test", 5), ("smc_observer", "test_extrapolation", 0)])
def test_a_shipped_cell_reproduces(job):
    want = next(r for r in _rows() if (r["policy"], r["split"], r["task"]) == job)
    got = study.fly(job)
    assert got["lost"] == want["lost"] and got["name"] == want["name"]
    for key in ("rms", "achieved_tv", "thrust_tv", "saturated"):
        if key in want:
            assert got[key] == pytest.approx(want[key], rel=1e-9, abs=1e-12), key


def test_the_docs_table_is_the_commands_output():
    text = study.markdown(_rows())
    assert (study.OUT / "splits.md").read_text() == text
    page = (study.ROOT / "docs" / "benchmark.md").read_text()
    begin = page.index("<!-- bluerov2_splits: begin")
    block = page[page.index("-->", begin) + 3 : page.index("<!-- bluerov2_splits: end -->")].strip("\n")
    assert block == text.strip("\n")
    assert {r["policy"] for r in _rows()} == set(study.POLICIES) and len(_rows()) == len(study.POLICIES) * 18
