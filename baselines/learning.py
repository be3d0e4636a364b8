"""PPO (and SAC) models from a config, and learning with the optional critic warm-up (the actor frozen)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from stable_baselines3 import PPO, SAC

from . import marl
from .caps import CapsPPO
from .cloning import behaviour_cloning
from .evaluation import EvalCallback

ALGOS = {"ppo": PPO, "sac": SAC}
#: ``precision``: the PPO update's matrix products in float32 (SB3's) or bfloat16 (:class:`Bf16Update`)
PRECISIONS = ("float32", "bfloat16")


def _float32_head(self: torch.nn.Linear, x: torch.Tensor) -> torch.Tensor:
    """A linear layer outside autocast, in float32: the action mean and the value, whose rounding the
    log-probability ratio and the value loss would feel."""
    with torch.autocast("cpu", enabled=False):
        return torch.nn.functional.linear(x.float(), self.weight, self.bias)


class Bf16Update:
    """PPO whose update (:meth:`train`) runs the hidden layers' matrix products in bfloat16 under torch's
    CPU autocast, about 1.3 times faster on a core with AVX-512 BF16 (``python
    benchmarks/train_speed.py --floor``). The parameters, the optimizer, the rollout (actions, their
    log-probabilities, the values) and the two heads stay float32, so the probability ratio is a float32
    mean's against the rollout's; a saved model is an ordinary SB3 one. Mixed in before the PPO class."""

    precision = "bfloat16"

    def _setup_model(self) -> None:
        super()._setup_model()  # type: ignore[misc]
        for head in (self.policy.action_net, self.policy.value_net):  # type: ignore[attr-defined]
            head.forward = _float32_head.__get__(head)

    def train(self) -> None:
        with torch.autocast("cpu", dtype=torch.bfloat16):
            super().train()  # type: ignore[misc]


class Bf16PPO(Bf16Update, PPO):
    """SB3's PPO with :class:`Bf16Update`."""


class Bf16CapsPPO(Bf16Update, CapsPPO):
    """:class:`~baselines.caps.CapsPPO` with :class:`Bf16Update`."""


def check_precision(cfg: dict[str, Any]) -> str:
    """The config's ``precision`` (default float32); bfloat16 needs PPO and a CPU with bfloat16 matrix
    products (torch's oneDNN build says so)."""
    value = cfg.get("precision", "float32")
    if not isinstance(value, str) or value not in PRECISIONS:
        raise ValueError(f"precision must be one of {list(PRECISIONS)}, got {value!r}")
    if value == "bfloat16" and cfg.get("algo") != "ppo":
        raise ValueError(f"precision = 'bfloat16' is PPO's update; this config has algo = {cfg.get('algo')!r}")
    if value == "bfloat16" and not torch.backends.mkldnn.is_available():
        raise ValueError("precision = 'bfloat16' needs torch's oneDNN CPU backend, which this torch build lacks")
    return value


class _SigmoidTanhFn(torch.autograd.Function):
    """tanh(x) as 2 sigmoid(2x) - 1, with tanh's own backward kernel ``g (1 - y^2)``. In place after one
    allocation: on this machine a second fresh minibatch-sized buffer per call cost more than the
    arithmetic (the memory comes back from the OS page by page)."""

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor) -> torch.Tensor:
        y = x.mul(2.0).sigmoid_().mul_(2.0).sub_(1.0)
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> torch.Tensor:
        (y,) = ctx.saved_tensors
        return torch.ops.aten.tanh_backward(grad, y)


class FastTanh(torch.nn.Module):
    """``nn.Tanh`` computed through the sigmoid: the same function within 2.5e-7 (float32 rounding),
    about 2.4 times faster on torch's CPU build, whose tanh is the slowest elementwise op of a PPO
    update (``python benchmarks/train_speed.py --ops``). It has no parameters, so swapping it in changes
    no state dict: see :func:`fast_activations`."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return _SigmoidTanhFn.apply(x)


def fast_activations(module: torch.nn.Module) -> int:
    """Replace every ``nn.Tanh`` inside ``module`` by :class:`FastTanh`, in place; the number replaced.

    Training only: SB3 saves a policy as its ``policy_kwargs`` and state dict, so a saved checkpoint
    still names ``nn.Tanh`` and loads in plain SB3, and its actions differ from the training-time
    network's by float32 rounding alone."""
    n = 0
    for name, child in list(module.named_children()):
        if type(child) is torch.nn.Tanh:
            setattr(module, name, FastTanh())
            n += 1
        else:
            n += fast_activations(child)
    return n


class _SpectralCap(torch.nn.Module):
    """The parametrization ``W -> W min(1, k / ||W||_2)``: a layer's spectral norm capped at ``k`` (the
    exact norm, an SVD of a small matrix). A cap, not a normalisation: a weight already within it is left
    as it is, so SB3's small initial action head (gain 0.01) keeps its near-zero start."""

    def __init__(self, k: float) -> None:
        super().__init__()
        self.k = float(k)

    def forward(self, weight: torch.Tensor) -> torch.Tensor:
        norm = torch.linalg.matrix_norm(weight, 2)
        return weight * torch.clamp(self.k / norm, max=1.0)


def check_lipschitz(table: Any) -> float:
    """The ``[lipschitz]`` table's ``bound``: a finite number > 0 (the actor's Lipschitz constant)."""
    if not isinstance(table, dict) or set(table) != {"bound"}:
        raise ValueError(
            f"[lipschitz] takes one key, bound (a number > 0), got {sorted(table) if isinstance(table, dict) else table!r}"
        )
    bound = table["bound"]
    if isinstance(bound, bool) or not isinstance(bound, (int, float)) or not 0 < bound < float("inf"):
        raise ValueError(f"[lipschitz] bound must be a finite number > 0, got {bound!r}")
    return float(bound)


def lipschitz_actor(model: Any, bound: float) -> int:
    """Cap the spectral norm of every layer of a PPO actor: 1 for each hidden layer, ``bound`` for the
    action head. tanh is 1-Lipschitz, so the mean action is then at most ``bound``-Lipschitz in the body
    features whatever the weights learn (spectral constraints on the actor as in the smooth-policy
    literature; LipsNet, Song et al., learns the bound instead). The critic is left free. The parameters
    stay the same objects (the optimizer keeps them); the exported actor holds the capped weights.
    Returns the number of layers constrained."""
    from torch.nn.utils import parametrize

    pol = model.policy
    hidden = [m for m in pol.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    for lin, k in [*((h, 1.0) for h in hidden), (pol.action_net, bound)]:
        parametrize.register_parametrization(lin, "weight", _SpectralCap(k))
    return len(hidden) + 1


def actor_parameters(model: Any) -> list[Any]:
    """The parameters of an SB3 PPO actor (policy branch, action head, log std)."""
    pol = model.policy
    return list(pol.mlp_extractor.policy_net.parameters()) + list(pol.action_net.parameters()) + [pol.log_std]


def _new_memory_inputs(cfg: dict[str, Any], folder: Path) -> int:
    """The error-memory columns a run's observation has beyond its ``init_actor``'s: MEMORY_DIM where the
    run's env observes an error memory and the actor's did not (its first layer is widened with zeros)."""
    from auv_formation_env.envs.observation import MEMORY_DIM

    from .actor import memory_time, read_json_object

    mine = float(cfg.get("env", {}).get("error_memory", 0.0) or 0.0)
    meta = read_json_object(folder / "meta.json") if (folder / "meta.json").exists() else {}
    return MEMORY_DIM if mine and not memory_time(meta) else 0


def _make_model(
    cfg: dict[str, Any], venv: Any, seed: int, out: Path, resume: Path | None
) -> tuple[Any, dict[str, Any]]:
    """A fresh model (behaviour-cloned if the config says so) or the one to resume; and what BC reported."""
    cls = ALGOS[cfg["algo"]]
    caps = dict(cfg.get("caps", {}))
    if caps:  # the CAPS smoothness terms in PPO's loss (baselines/caps.py)
        if cfg["algo"] != "ppo":
            raise ValueError("[caps] regularises PPO's loss: it needs algo = 'ppo'")
        unknown = sorted(set(caps) - {"temporal", "spatial", "sigma"})
        if unknown:
            raise ValueError(f"[caps]: unknown key(s) {unknown}; known are ['sigma', 'spatial', 'temporal']")
        cls = CapsPPO
    precision = check_precision(cfg)
    if precision == "bfloat16":
        cls = Bf16CapsPPO if caps else Bf16PPO
    lipschitz = check_lipschitz(cfg["lipschitz"]) if "lipschitz" in cfg else None
    if lipschitz is not None and (cfg["algo"] != "ppo" or resume or cfg.get("init_actor") or "critic" in cfg):
        raise ValueError("[lipschitz] constrains a fresh PPO actor: it takes algo = 'ppo', no --resume, no "
                         "init_actor and no split critic")  # fmt: skip
    if resume:
        model = cls.load(str(resume), env=venv, device="cpu", tensorboard_log=str(out / "tb"))
        fast_activations(model.policy)
        return model, {}
    hp = dict(cfg.get("hyperparameters", {}))
    pk = hp.pop("policy_kwargs", {})
    policy: Any = "MlpPolicy"
    if "critic" in cfg:  # IPPO ("local") or MAPPO ("central"): the same actor, the critic's columns differ
        policy, pk = marl.SplitCriticPolicy, pk | {"critic": cfg["critic"]}
    if caps:
        hp |= {f"caps_{k}": v for k, v in caps.items()}
    model = cls(
        policy, venv, seed=seed, device="cpu", tensorboard_log=str(out / "tb"), policy_kwargs=pk, verbose=0, **hp
    )
    fast_activations(model.policy)
    info: dict[str, Any] = {}
    if precision != "float32":
        info["precision"] = precision
    if lipschitz is not None:  # before any behaviour cloning, so that it too fits the constrained actor
        lipschitz_actor(model, lipschitz)
        info["lipschitz_bound"] = lipschitz
    if cfg.get("init_actor"):  # start from a shipped actor (its weights; the critic starts fresh); "" for none
        folder = Path(__file__).parent.parent / cfg["init_actor"]
        new = _new_memory_inputs(cfg, folder)
        marl.load_actor_weights(model, folder, new_inputs=new)
        info["init_actor"] = cfg["init_actor"]
        if new:
            info["init_actor_new_inputs"] = new
    if cfg.get("bc", {}).get("enabled"):
        info |= behaviour_cloning(model, cfg, seed)
    return model, info


def _learn(
    model: Any, cfg: dict[str, Any], cb: EvalCallback, steps: int, name: str, fresh: bool, progress: bool
) -> None:
    """PPO/SAC learning, after an optional critic warm-up with the actor frozen (a fresh PPO run only)."""
    warmup = int(cfg.get("critic_warmup_steps", 0)) if fresh else 0
    if warmup:  # fit the value function to the start's returns before the actor moves
        if cfg["algo"] != "ppo":
            raise ValueError("critic_warmup_steps needs algo = 'ppo'")
        frozen = actor_parameters(model)
        for p in frozen:
            p.requires_grad_(False)
        cb.phase = "critic_warmup"
        model.learn(total_timesteps=warmup, callback=cb, progress_bar=progress, tb_log_name=name)
        for p in frozen:
            p.requires_grad_(True)
        cb.phase = "rl"
        cb.updates_before_rl = model._n_updates
    model.learn(
        total_timesteps=max(steps - model.num_timesteps, 0) if warmup else steps,
        callback=cb,
        progress_bar=progress,
        reset_num_timesteps=fresh and not warmup,
        tb_log_name=name,
    )
