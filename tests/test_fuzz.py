"""Property-based fuzzing of the scenario boundary (hypothesis): a named error or a finite run, nothing else."""

import copy

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from studies.fuzz import BAD_VALUES, _delete, _set, paths, preset_dicts, run_case  # noqa: E402

BASES = preset_dicts()
CASES = [(name, path) for name, d in sorted(BASES.items()) for path in paths(d)]


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(
    case=st.sampled_from(CASES),
    value=st.one_of(
        st.sampled_from(BAD_VALUES),
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(min_value=-(2**80), max_value=2**80),
        st.text(max_size=3),
        st.lists(st.one_of(st.none(), st.floats(), st.integers()), max_size=7),
    ),
    delete=st.booleans(),
)
def test_mutated_preset_gives_a_named_error_or_a_finite_run(case, value, delete):
    name, path = case
    data = copy.deepcopy(BASES[name])
    if delete:
        _delete(data, path)
    else:
        _set(data, path, value)
    outcome, detail = run_case(data, path)
    assert outcome in ("named_error", "accepted_finite"), f"{name}: {path} = {value!r}: {outcome}: {detail}"


def test_the_checker_tells_an_unnamed_error_from_a_named_one():
    """The oracle itself: numpy's message or a message without the field is not 'named'."""

    from studies import fuzz

    base = copy.deepcopy(BASES["paper_full"])
    _set(base, ("formation", "offsets", 1), None)
    assert run_case(base, ("formation", "offsets", 1))[0] == "named_error"
    original = fuzz.UNNAMED
    try:  # pretend the package let numpy's phrasing through: the checker must flag it
        fuzz.UNNAMED = original + ("formation.offsets",)
        assert run_case(base, ("formation", "offsets", 1))[0] == "unnamed_error"
    finally:
        fuzz.UNNAMED = original
    good = copy.deepcopy(BASES["paper_full"])
    assert run_case(good, ("name",)) == ("accepted_finite", "")


def test_fuzz_command_counts(tmp_path):
    from studies.cli import main

    out = tmp_path / "fuzz.json"
    assert main(["fuzz", "--cases", "200", "--seed", "5", "--quiet", "--out", str(out)]) == 0
    import json

    r = json.loads(out.read_text())
    assert r["cases"] == 200 and sum(r["counts"].values()) == 200
    assert r["counts"]["named_error"] > 0 and r["counts"]["accepted_finite"] > 0
