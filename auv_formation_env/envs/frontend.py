"""What every front end shares: spaces, action checks, infos, seeds, reset options, rendering.

The four front ends (PettingZoo parallel, Gymnasium single, Gymnasium vector,
SB3 VecEnv) are thin views on one :class:`~auv_formation_env.envs.task.FormationTask`;
each of them calls the helpers here instead of writing its own, so a space, a
check or an info key is defined once.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from gymnasium import spaces

from .._fields import short
from .kernel import OBS_BOUND
from .observation import BODY_CLIP, BODY_DIM, MEMORY_DIM
from .options import StepResult
from .task import FormationTask

RENDER_MODES = ("human", "rgb_array")


# --------------------------------------------------------------------------
# spaces
# --------------------------------------------------------------------------
def raw_observation_bounds(task: FormationTask) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of one agent's raw observation: exact where the value is known to be bounded (the
    slot mask in [0, 1], the edge weights in [0, max a_ij] (in [0, 1] without edges: no dimension has zero
    width), the pinning gain in [0, max b_i]); every other component within +-``task.obs_high``, where the
    kernel clips it (reaching it ends the episode: state_exploded): OBS_BOUND before version 3, the
    bounds the episode's limits guarantee from it (:func:`~.observation.raw_observation_high`)."""
    from .kernel import split_observation

    high = task.obs_high.astype(np.float32)
    low = -high
    idx = split_observation(np.arange(task.obs_dim), task.max_degree)  # each field's indices
    graph = task.scenario.graph
    for part, top in (
        (idx["neighbours"]["mask"], 1.0),
        (idx["neighbours"]["weight"], float(np.max(graph.adjacency, initial=0.0))),
        (idx["pinning"], float(np.max(graph.pinning, initial=0.0))),
    ):
        low[np.asarray(part)] = 0.0
        # (a fleet without edges, one vehicle, has weights that are always 0: [0, 1] rather than a
        # zero-width [0, 0], which a normaliser such as SuperSuit's divides by)
        high[np.asarray(part)] = top if top > 0 else 1.0
    return low, high


def agent_observation_space(task: FormationTask) -> spaces.Box:
    """One agent's observation (``observation_type``): raw, with the bounds of :func:`raw_observation_bounds`,
    or the body features in [-10, 10]; with ``observe_action`` the agent's last command in [-1, 1] follows,
    with ``error_memory`` its error memory's features in [-10, 10]."""
    if task.observation_type == "body":
        low, high = np.full(BODY_DIM, -BODY_CLIP, np.float32), np.full(BODY_DIM, BODY_CLIP, np.float32)
    else:
        low, high = raw_observation_bounds(task)
    if task.observe_action:  # the agent's own last command, in [-1, 1]
        low = np.concatenate([low, np.full(task.action_dim, -1.0, np.float32)])
        high = np.concatenate([high, np.full(task.action_dim, 1.0, np.float32)])
    if task.error_memory:  # the error memory's features, in [-10, 10]
        low = np.concatenate([low, np.full(MEMORY_DIM, -BODY_CLIP, np.float32)])
        high = np.concatenate([high, np.full(MEMORY_DIM, BODY_CLIP, np.float32)])
    return spaces.Box(low, high, dtype=np.float32)


def agent_action_space(task: FormationTask | None = None) -> spaces.Box:
    """One agent's normalised action (force, commanded acceleration or, with ``action_type="thrusters"``,
    one command per thruster; see the env docstring)."""
    return spaces.Box(-1.0, 1.0, (6 if task is None else task.action_dim,), np.float32)


def joint_spaces(task: FormationTask) -> tuple[spaces.Box, spaces.Box]:
    """The centralised view's (observation, action) spaces: the agents' concatenated."""
    one = agent_observation_space(task)
    n = task.n_agents
    return (
        spaces.Box(np.tile(one.low, n), np.tile(one.high, n), dtype=np.float32),
        spaces.Box(-1.0, 1.0, (n * task.action_dim,), np.float32),
    )


def state_space(task: FormationTask) -> spaces.Box:
    """The global state for centralised critics: every value is reported within +-OBS_BOUND (a state
    beyond it ends the episode and reads the bound), the time t >= 0."""
    low = np.full(task.state_dim, -OBS_BOUND, dtype=np.float32)
    low[task.n_agents * 12] = 0.0  # t
    return spaces.Box(low, np.float32(OBS_BOUND), dtype=np.float32)


def check_split(task: FormationTask, obs: Any, width: int, what: str = "an observation") -> np.ndarray:
    """The argument of a front end's split_observation as an array whose last axis has ``width`` real
    numbers; split_observation names the parts of the raw layout only."""
    if task.observation_type != "raw":
        raise ValueError(
            f"split_observation names the parts of the raw observation; this env has observation_type="
            f"{short(task.observation_type)} (its features are listed in auv_formation_env.envs.observation)"
        )
    try:
        arr = np.asarray(obs)
    except ValueError:  # ragged
        arr = np.asarray(None)
    if arr.ndim < 1 or arr.shape[-1] != width or arr.dtype.kind not in "biuf":
        raise ValueError(
            f"split_observation: expected {what} of {width} real numbers in the last axis, got {arr.dtype} of "
            f"shape {arr.shape}"
        )
    return arr


# --------------------------------------------------------------------------
# actions
# --------------------------------------------------------------------------
def array_action(action: Any, shape: tuple[int, ...], where: str = "action") -> np.ndarray:
    """An action (one agent's, joint or batched) -> float array of ``shape``; refuses, naming ``where``,
    what numpy would silently coerce (strings, complex, objects, ragged lists), a wrong shape and
    non-finite values."""
    try:
        arr = np.asarray(action)
    except ValueError:  # ragged nesting
        arr = np.asarray(None)
    if arr.dtype.kind not in "biuf":
        raise ValueError(f"{where} must be real numbers, got {arr.dtype} ({short(action)})")
    if arr.shape != shape:
        raise ValueError(f"{where} must have shape {shape}, got {arr.shape}")
    a = arr.astype(float)
    if not np.isfinite(a).all():
        bad = tuple(np.argwhere(~np.isfinite(a))[0].tolist())
        raise ValueError(f"{where} contains a non-finite value at index {bad}")
    return a


def agent_actions(actions: Any, agents: list[str], dim: int = 6) -> np.ndarray:
    """A PettingZoo action dict -> [N, dim], every problem named by agent."""
    if not isinstance(actions, dict):
        raise TypeError(f"actions must be a dict agent -> action, got {type(actions).__name__}")
    if len(actions) != len(agents) or not all(ag in actions for ag in agents):
        missing = sorted(set(agents) - set(actions))
        extra = sorted(set(actions) - set(agents), key=str)
        raise ValueError(f"actions must name every live agent exactly once; missing {missing}, unknown {extra}")
    rows = [actions[ag] for ag in agents]
    # the common case, real arrays of the right shape, checked once as a block (the per-step cost of the
    # single env); anything else goes through array_action, which names the agent and the problem
    if all(type(x) is np.ndarray and x.shape == (dim,) and x.dtype.kind in "biuf" for x in rows):
        out = np.array(rows, dtype=float)
        if np.isfinite(out).all():
            return out
    return np.stack([array_action(actions[ag], (dim,), f"action of {ag}") for ag in agents])


# --------------------------------------------------------------------------
# infos
# --------------------------------------------------------------------------
INFO_KEYS = ("e1", "e1_dot", "formation_error", "tau", "saturated")
#: the infos' extra keys for vehicles with thrusters: each thruster's thrust [M] and the generalized force
#: it gives [6], after the step (``tau`` is what was commanded)
THRUSTER_INFO_KEYS = ("thrust", "tau_achieved")


def info_keys(r: StepResult) -> tuple[str, ...]:
    """The per-agent array keys of a step's infos: :data:`INFO_KEYS`, and with thrusters
    :data:`THRUSTER_INFO_KEYS` (the same keys at every step and reset of one env)."""
    return INFO_KEYS + THRUSTER_INFO_KEYS if r.thrust is not None else INFO_KEYS


def termination_code(r: StepResult, b: int) -> int:
    """Why fleet ``b`` terminated this step, as an int: 0 while running, else a key of
    :data:`~auv_formation_env.envs.kernel.TERMINATION_REASONS` (:func:`termination_reason` names it).

    An int at every step, not a string now and then: buffers that stack infos (Tianshou's, TorchRL's
    specs, Gymnasium's vector infos) need every step's keys and types to be the same, and TorchRL
    turns only numbers into tensors."""
    return int(r.termination_code[b]) if r.terminated[b] else 0


def joint_info(r: StepResult, b: int) -> dict[str, Any]:
    """Fleet ``b``'s info: [N, 6] arrays of :data:`INFO_KEYS`, ``t`` and ``termination_code`` (an int, 0
    unless the step terminated)."""
    info: dict[str, Any] = {k: getattr(r, k)[b] for k in info_keys(r)}
    info["t"] = float(r.t[b])
    info["termination_code"] = termination_code(r, b)
    return info


def agent_infos(r: StepResult, b: int, agents: list[str]) -> dict[str, dict[str, Any]]:
    """Fleet ``b``'s info per agent: each of :data:`INFO_KEYS` as 6 values, ``t`` and ``termination_code``."""
    e1, e1_dot, fe, tau, sat = r.e1[b], r.e1_dot[b], r.formation_error[b], r.tau[b], r.saturated[b]
    t, code = float(r.t[b]), termination_code(r, b)
    infos = {  # (indexing rows is faster than iterating them, and this runs every step)
        ag: {
            "e1": e1[i],
            "e1_dot": e1_dot[i],
            "formation_error": fe[i],
            "tau": tau[i],
            "saturated": sat[i],
            "t": t,
            "termination_code": code,
        }
        for i, ag in enumerate(agents)
    }
    if r.thrust is not None:
        for i, ag in enumerate(agents):
            infos[ag]["thrust"], infos[ag]["tau_achieved"] = r.thrust[b, i], r.tau_achieved[b, i]
    return infos


def vector_infos(r: StepResult) -> dict[str, Any]:
    """Batched infos in Gymnasium's vector convention (each key [B, ...] with its ``_key`` mask): the keys
    the sync and async vector modes give, so wrappers see one format whatever the mode."""
    B = len(r.t)
    infos: dict[str, Any] = {}
    for k in info_keys(r):
        infos[k], infos[f"_{k}"] = getattr(r, k), np.ones(B, dtype=bool)
    infos["t"], infos["_t"] = r.t, np.ones(B, dtype=bool)
    infos["termination_code"] = np.where(r.terminated, r.termination_code, 0).astype(np.int64)
    infos["_termination_code"] = np.ones(B, dtype=bool)
    return infos


# --------------------------------------------------------------------------
# seeds and reset options
# --------------------------------------------------------------------------
def check_seed(seed: Any, where: str = "seed") -> int | None:
    """A reset seed: None or an integer (numpy integers too); 1.5, "7" or True are refused, not coerced."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{where} must be an int or None, got {type(seed).__name__} {short(seed)}")
    if seed < 0:
        raise ValueError(f"{where} must be >= 0, got {short(seed)}")
    return int(seed)


def fleet_seeds(seed: Any, num_fleets: int) -> list[int | None]:
    """Seeds of ``num_fleets`` fleets: None, one int (fleet b gets seed + b), or one per fleet."""
    if isinstance(seed, np.ndarray) and seed.ndim == 0:  # np.array(3): one seed
        seed = seed[()]
    if not isinstance(seed, (list, tuple, np.ndarray)):
        s = check_seed(seed)
        return [None if s is None else s + b for b in range(num_fleets)]
    seeds = list(seed)
    if len(seeds) != num_fleets:
        raise ValueError(f"seed: {len(seeds)} seeds for {num_fleets} environments")
    return [check_seed(x, f"seed[{k}]") for k, x in enumerate(seeds)]


# --------------------------------------------------------------------------
# rendering
# --------------------------------------------------------------------------
def check_render_mode(render_mode: str | None) -> str | None:
    if render_mode is not None and (not isinstance(render_mode, str) or render_mode not in RENDER_MODES):
        raise ValueError(f"render_mode must be one of {list(RENDER_MODES)} or None, got {short(render_mode)}")
    return render_mode


class FleetView:
    """Rendering of one fleet of a task (its trail, the matplotlib renderer): shared by every front end.

    The renderer is created on the first frame and dropped when pickled or
    copied (it holds matplotlib objects), so an env that has rendered can be
    pickled and deep-copied; the copy makes its own renderer when it draws.
    """

    def __init__(self, task: FormationTask, render_mode: str | None, fleet: int = 0) -> None:
        self.task = task
        self.render_mode = check_render_mode(render_mode)
        self.fleet = fleet
        self.trail: deque[np.ndarray] = deque(maxlen=400)
        self._renderer: Any = None

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_renderer"] = None
        return state

    def restart(self) -> None:
        """A new episode: the trail starts at the first pose."""
        self.trail.clear()
        self.trail.append(self.task.sim.eta[self.fleet, :, :3].copy())

    def after_step(self) -> None:
        """Record the pose (when rendering) and draw a frame in human mode."""
        if self.render_mode is not None:
            self.trail.append(self.task.sim.eta[self.fleet, :, :3].copy())
        if self.render_mode == "human":
            self.render()

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        if not self.trail:
            raise RuntimeError("render() called before reset(): there is no state to draw yet")
        try:
            from .render import FormationRenderer  # matplotlib only when rendering
        except ModuleNotFoundError as exc:
            raise ModuleNotFoundError(
                f"render() draws with matplotlib, which is not installed ({exc.name}): pip install matplotlib, "
                'or install this package with the plot extra (pip install -e ".[plot]")'
            ) from exc

        if self._renderer is None:
            self._renderer = FormationRenderer(self.task.scenario, human=self.render_mode == "human")
        sim, b = self.task.sim, self.fleet
        frame = self._renderer.draw(sim.eta[b], np.array(self.trail), sim.reference()[0][b], float(sim.t[b]))
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def render_metadata(task: FormationTask) -> dict[str, Any]:
    """Render metadata with frames at the control rate, so recorded videos play in real time."""
    return {"render_modes": list(RENDER_MODES), "render_fps": int(round(1.0 / task.scenario.dt))}
