"""DQN configuration (frozen, hashable) and the study's two training regimes."""

from __future__ import annotations

import dataclasses

from trafficjax.env import EnvConfig
from trafficjax.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class DQNConfig:
    """Hyper-parameters; defaults follow the study (two layers, γ = 0.9, ε 0.9 → 0.1 per episode)."""

    env: EnvConfig = EnvConfig()
    num_envs: int = 64  # environments stepped in parallel
    episodes: int = 40  # per environment
    hidden: int = 144
    dueling: bool = False
    learning_rate: float = 1e-3
    gamma: float = 0.9
    buffer_size: int = 50_000  # transitions
    batch_size: int = 256
    learning_starts: int = 1_000  # transitions before the first gradient step
    updates_per_step: int = 1  # gradient steps per parallel environment step
    value_decomposition: bool = False  # train Σ_i Q_i on Σ_i r_i (VDN) instead of each head on r_i
    target_every: int = 50  # gradient steps between target-network copies
    eps_start: float = 0.9
    eps_end: float = 0.1
    eps_decay: float = 0.05  # subtracted per episode
    explore_max_steps: int = 1  # longest εz-greedy hold in decisions; 1 = plain ε-greedy (the study's)
    explore_zeta: float = 2.0  # hold lengths n have P(n) ∝ n^−zeta (Dabney et al. 2021)
    max_grad_norm: float = 10.0
    layer_norm: bool = False  # LayerNorm in the Q-network (use it with PQN)
    # PQN (algorithm="pqn", Gallici et al. 2024): no replay or target network; each episode's
    # transitions give Q(λ) targets and `epochs` × `minibatches` gradient steps.
    algorithm: str = "dqn"  # "dqn" (the study's) or "pqn"
    td_lambda: float = 0.65
    epochs: int = 8
    minibatches: int = 32

    def __post_init__(self):
        positive = (
            "num_envs",
            "episodes",
            "hidden",
            "buffer_size",
            "batch_size",
            "updates_per_step",
            "target_every",
            "explore_max_steps",
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int) and value > 0):
                raise ConfigError(f"DQN {name} must be a positive integer, got {value!r}")
        if not 0 <= self.gamma < 1:
            raise ConfigError(f"DQN gamma must be in [0, 1), got {self.gamma}")
        if not 0 <= self.eps_end <= self.eps_start <= 1:
            raise ConfigError(f"DQN needs 0 ≤ eps_end ≤ eps_start ≤ 1, got {self.eps_end}, {self.eps_start}")
        if self.algorithm not in ("dqn", "pqn"):
            raise ConfigError(f"DQN algorithm must be 'dqn' or 'pqn', got {self.algorithm!r}")
        if not 0 <= self.td_lambda <= 1:
            raise ConfigError(f"DQN td_lambda must be in [0, 1], got {self.td_lambda}")
        if self.learning_rate <= 0 or self.eps_decay < 0:
            raise ConfigError("DQN learning_rate must be positive and eps_decay non-negative")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> DQNConfig:
        env = dict(data["env"])
        env["speeds_kmh"] = tuple(env["speeds_kmh"])
        return cls(**{**data, "env": EnvConfig(**env)})


# The study's regimes. SRC: high demand, {30, 45, 60} km/h, 2,500 s episodes. SRC-TL: trained on
# low demand with {20, 40, 60} km/h and 1,200 s episodes, evaluated unchanged on another
# high-demand pattern (``eval_demand``).
REGIMES = {
    "src": {"demand": "high", "speeds_kmh": (30.0, 45.0, 60.0), "horizon_s": 2500.0, "eval_demand": "high"},
    "src-tl": {"demand": "low", "speeds_kmh": (20.0, 40.0, 60.0), "horizon_s": 1200.0, "eval_demand": "high_alt"},
}


# Rewards (EnvConfig fields). ``study``: the study's −α_d·[ρ > ρ*] + β_v·v per super-segment.
# ``throughput``: the same plus β_x = 1 times the network's exit flow over its exit capacity in
# every segment's reward (our extension): on mainz_a60 the study's reward scores the
# throughput-best constant policy (30 km/h on s07_bottleneck: +6.3 % vehicles arrived) below
# 60 km/h everywhere, so an exact optimiser of it cannot find that policy (docs/rl.md).
REWARDS = {"study": {}, "throughput": {"exit_weight": 1.0}}


# Training recipes: every ``trafficjax train`` option a recipe fixes, before the user's flags.
# ``default``: the best we know on mainz_a60 (PQN + value decomposition + the throughput reward,
# 1,024 environments × 30 episodes; docs/rl.md). ``study``: the study's DQN and reward exactly.
RECIPES = {
    "default": {
        "algorithm": "pqn",
        "reward": "throughput",
        "value_decomposition": True,
        "num_envs": 1024,
        "episodes": 30,
    },
    "study": {"algorithm": "dqn", "reward": "study", "value_decomposition": False, "num_envs": 64, "episodes": 40},
}


def regime_config(
    regime: str, scenario: str = "mainz_a60", model: str = "ctm", reward: str = "study", **overrides
) -> DQNConfig:
    """A ``DQNConfig`` for a named regime and reward; ``overrides`` set DQN fields (e.g. num_envs)."""
    if regime not in REGIMES:
        raise ConfigError(f"unknown regime {regime!r}; choose from {sorted(REGIMES)}")
    if reward not in REWARDS:
        raise ConfigError(f"unknown reward {reward!r}; choose from {sorted(REWARDS)}")
    r = REGIMES[regime]
    env = EnvConfig(
        scenario=scenario,
        model=model,
        demand=r["demand"],
        speeds_kmh=r["speeds_kmh"],
        horizon_s=r["horizon_s"],
        **REWARDS[reward],
    )
    return DQNConfig(env=env, **overrides)
