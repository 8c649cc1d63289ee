"""``trafficjax evaluate DIR|CHECKPOINT``: measures of a trained policy (and of no control)."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("evaluate", help="evaluate a trained DQN checkpoint against no control")
    p.add_argument("checkpoint", help="checkpoint directory (or its meta.json)")
    p.add_argument("--demand", default=None, help="demand pattern (default: the regime's evaluation pattern)")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--compliance", type=float, default=1.0)
    return p


def evaluate_policy(checkpoint, *, demand=None, seeds=5, compliance=1.0):
    """The checkpoint's greedy policy and no control on the same seeds: two ``SimulationResult``s."""
    from trafficjax import simulate
    from trafficjax.dqn.checkpoint import load_meta
    from trafficjax.dqn.config import REGIMES

    meta = load_meta(checkpoint)
    env = meta["config"].env
    demand = demand or REGIMES[meta["regime"]]["eval_demand"]
    common = dict(model=env.model, seeds=seeds, horizon_s=env.horizon_s, demand=demand, compliance=compliance)
    policy = simulate(env.scenario, controller=f"dqn:{checkpoint}", **common)
    base = simulate(env.scenario, controller="no-control", **common)
    return policy, base


def run(args) -> int:
    policy, base = evaluate_policy(args.checkpoint, demand=args.demand, seeds=args.seeds, compliance=args.compliance)
    print(policy.table())
    print()
    print(f"{'change vs no-control':<20}")
    for name in ("VEHARR", "DELAYAVG", "TTS", "SPEEDAVG"):
        b, p = base.measures[name].mean(), policy.measures[name].mean()
        print(f"  {name:<12} {b:>10.1f} → {p:>10.1f}  ({100 * (p - b) / b:+.1f} %)")
    return 0
