"""The command line: help that lists every command and option, one-line argparse errors for bad values,
unknown policies named with what is known, and nothing created before the input is checked."""

from __future__ import annotations

import pytest

from studies.cli import build_parser, main


def test_help_lists_every_command_and_every_option_has_help(capsys):
    with pytest.raises(SystemExit):
        main(["-h"])
    text = capsys.readouterr().out
    assert "``" not in text
    for cmd in ("reproduce", "sweep", "gallery", "robust", "fuzz"):
        assert f"auv-formation {cmd}" in text or cmd in text
    ap = build_parser()
    parsers = [ap, *next(a for a in ap._actions if a.dest == "cmd").choices.values()]
    missing = [f"{p.prog} {a.option_strings}" for p in parsers for a in p._actions if a.option_strings and not a.help]
    assert not missing, missing


def test_robust_help_lists_the_policies_and_conditions(capsys):
    with pytest.raises(SystemExit):
        main(["robust", "-h"])
    text = " ".join(capsys.readouterr().out.split())
    for name in ("bioinspired", "smc_phi3", "residual_robust", "scratch/paper", "delay", "rate"):
        assert name in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["robust", "--seeds", "x"], "argument --seeds: expected a positive integer, got 'x'"),
        (["robust", "--seeds", "0"], "argument --seeds: expected a positive integer, got 0"),
        (["robust", "--conditions", "dely"], "invalid choice: 'dely'"),
        (["fuzz", "--cases", "-3"], "argument --cases: expected a positive integer"),
        (["sweep", "--hs", "nan"], "argument --hs: expected a positive finite number"),
        (["--dt", "0"], "argument --dt: expected a positive finite number"),
        (["robust", "--policies", "residul"], "unknown policy 'residul': reference controllers are bioinspired"),
        (["robust", "--scenario", "nope"], "unknown scenario preset 'nope'"),
    ],
)
def test_bad_values_are_one_line_errors_and_create_nothing(argv, message, tmp_path, capsys):
    out = tmp_path / "never"
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--out", str(out)] if argv[0] in ("robust", "sweep") else argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_an_unwritable_out_is_named_in_one_line_with_the_subcommands_usage(capsys, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(SystemExit) as exc:
        main(
            ["robust", "--out", str(blocker / "inside"), "--policies", "zero", "--conditions", "ideal", "--seeds", "1"]
        )
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "auv-formation robust: error: --out" in err and "cannot write there" in err
    assert "usage: auv-formation robust" in err and "Traceback" not in err


def test_a_nul_in_a_path_is_named(capsys):
    """A NUL cannot reach argv, but a library caller can pass one: the scenario file, the policy and the
    output folder are each named, never Python's bare "embedded null byte"."""
    import auv_formation_env
    from agents.policy import load_policy

    with pytest.raises(ValueError, match=r"scenario file 'a\\x00b.toml': cannot be read"):
        auv_formation_env.parallel_env("a\x00b.toml")
    with pytest.raises(FileNotFoundError, match=r"no policy or checkpoint 'runs/a\\x00b'"):
        load_policy("runs/a\x00b", auv_formation_env.parallel_env("paper"))
    with pytest.raises(SystemExit) as exc:
        main(["gallery", "--out", "a\x00b"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert r"--out 'a\x00b': cannot write there" in err and "Traceback" not in err


@pytest.mark.parametrize("module", ["studies.benchmark", "studies.inputs", "studies.current", "baselines.train"])
def test_command_help_is_plain_text_with_its_own_name(module):
    """--help prints the docstring without reST markup, under the command's real name."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith(f"usage: python -m {module}"), out.stdout[:200]
    for markup in ("``", ":func:", ":mod:", ":data:", ":class:"):
        assert markup not in out.stdout, markup
