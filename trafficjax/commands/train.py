"""``trafficjax train SCENARIO --regime src|src-tl [--recipe default|study]``: train a speed-limit policy.

A recipe fixes the learner, reward, environments and episodes (``trafficjax.dqn.config.RECIPES``);
each flag given overrides its recipe's value. A flag of one learner only (``--updates``: replay
DQN) given for the other is refused with a one-line error rather than ignored, so that a run never
silently trains without a setting its command line asked for.
"""

from __future__ import annotations

import argparse
from pathlib import Path

# trafficjax.dqn.config.RECIPES, named here so that building the parser imports no JAX code
RECIPE_NAMES = ("default", "study")


def add_parser(sub):
    p = sub.add_parser("train", help="train a DQN speed-limit policy (regimes src, src-tl)")
    p.add_argument("scenario", help="built-in name or scenario file")
    p.add_argument("--regime", default="src", choices=["src", "src-tl"])
    p.add_argument("--model", default="ctm", help="traffic model (default: ctm)")
    p.add_argument(
        "--recipe",
        default="default",
        choices=RECIPE_NAMES,
        help="default: the best we know (PQN + VDN + throughput reward, 1,024 envs x 30 episodes); "
        "study: the study's DQN and reward (64 envs x 40 episodes)",
    )
    p.add_argument(
        "--reward",
        default=None,
        choices=["study", "throughput"],
        help="the study's per-segment reward, or with 3 x the network exit flow added (docs/rl.md); "
        "default: the recipe's",
    )
    p.add_argument("--envs", type=int, default=None, help="parallel environments (default: the recipe's)")
    p.add_argument("--episodes", type=int, default=None, help="training episodes (default: the recipe's)")
    p.add_argument(
        "--updates",
        type=int,
        default=None,
        help="replay DQN only: gradient steps per parallel step (default: 1); PQN does epochs x minibatches",
    )
    p.add_argument(
        "--vdn",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="train the sum of the segment heads on the summed reward (value decomposition) instead of each head "
        "alone; default: the recipe's",
    )
    p.add_argument(
        "--algorithm",
        default=None,
        choices=["dqn", "pqn"],
        help="the study's DQN, or PQN (λ-returns, no replay or target network, LayerNorm; docs/rl.md); "
        "default: the recipe's",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="output directory (default: runs/<scenario>-<regime>)")
    runs = p.add_mutually_exclusive_group()
    runs.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    runs.add_argument("--force", action="store_true", help="delete the run in --out and start over")
    return p


# Flags that set a field of one learner only: flag -> (field, the learner it belongs to)
LEARNER_FLAGS = {"updates": ("updates_per_step", "dqn")}


def run(args) -> int:
    from trafficjax.dqn.config import RECIPES, regime_config
    from trafficjax.dqn.run import train_regime
    from trafficjax.errors import ConfigError

    given = {
        "algorithm": args.algorithm,
        "reward": args.reward,
        "value_decomposition": args.vdn,
        "num_envs": args.envs,
        "episodes": args.episodes,
    }
    recipe = {**RECIPES[args.recipe], **{k: v for k, v in given.items() if v is not None}}
    for flag, (field, learner) in LEARNER_FLAGS.items():
        value = getattr(args, flag)
        if value is not None and recipe["algorithm"] != learner:
            source = "--algorithm" if args.algorithm else f"recipe {args.recipe!r}"
            raise ConfigError(
                f"--{flag} is a {learner.upper()} option, but this run trains {recipe['algorithm'].upper()} "
                f"({source}): drop --{flag} or add --algorithm {learner}"
            )
        if value is not None:
            recipe[field] = value
    config = regime_config(args.regime, scenario=args.scenario, model=args.model, **recipe)
    out = args.out or Path("runs") / f"{Path(args.scenario).stem}-{args.regime}"
    result = train_regime(config, out, regime=args.regime, seed=args.seed, resume=args.resume, force=args.force)
    last = result["history"][-1]
    print(f"trained {args.regime} on {args.scenario}: final mean return {last['episode_return']:.2f}; wrote {out}")
    return 0
