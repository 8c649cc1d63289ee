"""``trafficjax train SCENARIO --regime src|src-tl``: train a DQN speed-limit policy."""

from __future__ import annotations

from pathlib import Path


def add_parser(sub):
    p = sub.add_parser("train", help="train a DQN speed-limit policy (regimes src, src-tl)")
    p.add_argument("scenario", help="built-in name or scenario file")
    p.add_argument("--regime", default="src", choices=["src", "src-tl"])
    p.add_argument("--model", default="ctm", help="traffic model (default: ctm)")
    p.add_argument(
        "--reward",
        default="study",
        choices=["study", "throughput"],
        help="the study's per-segment reward, or with the network exit flow added (docs/rl.md)",
    )
    p.add_argument("--envs", type=int, default=64, help="parallel environments (default: 64)")
    p.add_argument("--episodes", type=int, default=40, help="training episodes (default: 40)")
    p.add_argument("--updates", type=int, default=1, help="gradient steps per parallel step (default: 1)")
    p.add_argument(
        "--vdn",
        action="store_true",
        help="train the sum of the segment heads on the summed reward (value decomposition) instead of each head alone",
    )
    p.add_argument(
        "--algorithm",
        default="dqn",
        choices=["dqn", "pqn"],
        help="the study's DQN, or PQN (λ-returns, no replay or target network, LayerNorm; docs/rl.md)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="output directory (default: runs/<scenario>-<regime>)")
    runs = p.add_mutually_exclusive_group()
    runs.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    runs.add_argument("--force", action="store_true", help="delete the run in --out and start over")
    return p


def run(args) -> int:
    from trafficjax.dqn.config import regime_config
    from trafficjax.dqn.run import train_regime

    config = regime_config(
        args.regime,
        scenario=args.scenario,
        model=args.model,
        reward=args.reward,
        num_envs=args.envs,
        episodes=args.episodes,
        updates_per_step=args.updates,
        value_decomposition=args.vdn,
        algorithm=args.algorithm,
        layer_norm=args.algorithm == "pqn",
    )
    out = args.out or Path("runs") / f"{Path(args.scenario).stem}-{args.regime}"
    result = train_regime(config, out, regime=args.regime, seed=args.seed, resume=args.resume, force=args.force)
    last = result["history"][-1]
    print(f"trained {args.regime} on {args.scenario}: final mean return {last['episode_return']:.2f}; wrote {out}")
    return 0
