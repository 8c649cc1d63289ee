"""trafficjax: fast, batched freeway traffic models and controllers in JAX."""

from trafficjax.compile_cache import enable_compile_cache
from trafficjax.ctm import CTM
from trafficjax.errors import ConfigError, ScenarioError
from trafficjax.gymnasium_env import register_envs
from trafficjax.metanet import METANET
from trafficjax.model import get_model, register_model
from trafficjax.rollout import use_cpu_cores
from trafficjax.scenario import Scenario, builtin_scenarios, load_scenario
from trafficjax.simulate import SimulationResult, simulate

register_envs()  # the Gymnasium ids (trafficjax/MainzA60-v0, ...)

__all__ = [
    "CTM",
    "METANET",
    "ConfigError",
    "Scenario",
    "ScenarioError",
    "SimulationResult",
    "builtin_scenarios",
    "enable_compile_cache",
    "get_model",
    "load_scenario",
    "register_model",
    "simulate",
    "use_cpu_cores",
]
__version__ = "0.1.0"
