"""The one-line notice a library user gets while numba compiles on first use (no silent 20-170 s wait)."""

from __future__ import annotations

import auv_formation_env.envs.core as core
from auv_formation_env import parallel_env
from auv_formation_env.physics.dynamics import rk4_step


def test_a_cached_kernel_is_known_and_an_uncompiled_one_is_not():
    parallel_env("paper").reset(seed=0)  # (the suite has compiled and cached the paper's kernels by now)
    assert not core._uncached((rk4_step,))

    def never_compiled() -> None:  # a function numba has no cache index for
        pass

    assert core._uncached((never_compiled,))


def test_the_notice_is_one_line_on_stderr_once_per_process_and_can_be_silenced(monkeypatch, capsys):
    monkeypatch.setattr(core, "_NOTICE_GIVEN", False)
    monkeypatch.setattr(core, "_uncached", lambda kernels: True)
    monkeypatch.setenv("AUV_FORMATION_QUIET", "1")
    parallel_env("paper")
    assert capsys.readouterr().err == ""
    monkeypatch.delenv("AUV_FORMATION_QUIET")
    parallel_env("paper")
    parallel_env("square4_bluerov2_lawnmower")
    err = capsys.readouterr().err
    assert err.count("compiling the simulation kernels") == 1 and err.count("\n") == 1
