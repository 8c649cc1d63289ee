"""trafficjax: fast, batched freeway traffic models and controllers in JAX."""

from trafficjax.compile_cache import enable_compile_cache
from trafficjax.ctm import CTM
from trafficjax.errors import ConfigError, ScenarioError
from trafficjax.metanet import METANET
from trafficjax.rollout import use_cpu_cores
from trafficjax.scenario import Scenario, builtin_scenarios, load_scenario
from trafficjax.simulate import SimulationResult, get_model, register_model, simulate

register_model(CTM)
register_model(METANET)

from trafficjax.gymnasium_env import register_envs  # noqa: E402  (needs the model registry)

register_envs()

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
