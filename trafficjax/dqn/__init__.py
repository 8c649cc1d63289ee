"""Deep Q-learning over super-segment states (Flax + Optax), trained as one jitted program."""

from trafficjax.dqn.buffer import ReplayBuffer, Transitions
from trafficjax.dqn.config import RECIPES, REGIMES, REWARDS, DQNConfig, regime_config
from trafficjax.dqn.make import make_train
from trafficjax.dqn.network import QNetwork
from trafficjax.dqn.train import (
    EpisodeLog,
    Exploration,
    Trainer,
    TrainState,
    epsilon,
    explore_durations,
    q_loss,
    select_action,
)

__all__ = [
    "RECIPES",
    "REGIMES",
    "REWARDS",
    "DQNConfig",
    "EpisodeLog",
    "Exploration",
    "QNetwork",
    "ReplayBuffer",
    "TrainState",
    "Trainer",
    "Transitions",
    "epsilon",
    "explore_durations",
    "make_train",
    "q_loss",
    "regime_config",
    "select_action",
]
