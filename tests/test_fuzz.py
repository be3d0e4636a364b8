"""Property-based fuzzing of the scenario boundary (hypothesis): a named error or a finite run, nothing else."""

import copy

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from qa.fuzz import BAD_VALUES, _delete, _set, paths, preset_dicts, run_case  # noqa: E402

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

    from qa import fuzz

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
    import json

    from studies.cli import main

    out = tmp_path / "fuzz.json"
    assert main(["fuzz", "--family", "scenario", "--cases", "60", "--seed", "5", "--quiet", "--out", str(out)]) == 0
    (r,) = json.loads(out.read_text())["families"]
    assert r["cases"] == 60 and sum(r["counts"].values()) == 60
    assert r["counts"]["named_error"] > 0 and r["counts"]["accepted_finite"] > 0
    assert "| scenario | 60 |" in out.with_suffix(".md").read_text()


@pytest.mark.parametrize("family", ["scenario", "file", "lifecycle", "checkpoint"])
def test_every_fuzz_family_gives_named_errors_or_finite_runs(family):
    """Each family's cases (drawn by hypothesis from the command's own generators), in this process
    under a per-case time limit: a named error or a finite run, never anything else."""
    import signal

    from qa.fuzz_families import GOOD, _Hang
    from qa.fuzz_run import run_one

    def alarm(signum, frame):  # noqa: ANN001, ANN202
        raise _Hang()

    @settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
    @given(seed=st.integers(0, 2**31 - 1), k=st.integers(0, 10**6))
    def check(seed, k):  # noqa: ANN001, ANN202
        old = signal.signal(signal.SIGALRM, alarm)
        signal.setitimer(signal.ITIMER_REAL, 20)
        try:
            outcome, what, detail = run_one(family, seed, k)
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
        assert outcome in GOOD, f"{family} case ({seed}, {k}): {what}: {outcome}: {detail}"

    check()


def test_the_guarded_runner_counts_a_hang_and_a_memory_blow_up(monkeypatch):
    """The command's child process turns a case past its time limit into 'hang' and one past the memory
    cap into 'memory', and goes on with the next case."""
    from qa import fuzz_families as ff
    from qa import fuzz_run as fr

    def case(rng):  # noqa: ANN001, ANN202
        k = int(rng.integers(3))
        if k == 0:
            return "sleep", lambda: (time.sleep(60), ("accepted_finite", ""))[1]
        if k == 1:
            return "allocate", lambda: ff._classify(lambda: bool(np.ones(10**10).sum()), (), False)
        return "fine", lambda: ("accepted_finite", "")

    import time

    import numpy as np

    monkeypatch.setitem(fr.CASES, "scenario", case)
    monkeypatch.setattr(fr, "CASE_SECONDS", 1)
    r = fr.run_family("scenario", 12, seed=1, quiet=True)
    c = r["counts"]
    assert c["hang"] > 0 and c["memory"] > 0 and c["accepted_finite"] > 0
    assert sum(c.values()) == 12
