"""``trafficjax evaluate DIR|CHECKPOINT``: measures of a trained policy (and of no control)."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("evaluate", help="evaluate a trained DQN checkpoint against no control")
    p.add_argument("checkpoint", help="checkpoint directory (or its meta.json)")
    p.add_argument("--demand", default=None, help="demand pattern (default: the regime's evaluation pattern)")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--compliance", type=float, default=1.0)
    return p


def run(args) -> int:
    from trafficjax import simulate
    from trafficjax.dqn.checkpoint import load_meta
    from trafficjax.dqn.config import REGIMES

    meta = load_meta(args.checkpoint)
    env = meta["config"].env
    demand = args.demand or REGIMES[meta["regime"]]["eval_demand"]
    common = dict(model=env.model, seeds=args.seeds, horizon_s=env.horizon_s, demand=demand, compliance=args.compliance)
    policy = simulate(env.scenario, controller=f"dqn:{args.checkpoint}", **common)
    base = simulate(env.scenario, controller="no-control", **common)
    print(policy.table())
    print()
    print(f"{'change vs no-control':<20}")
    for name in ("VEHARR", "DELAYAVG", "TTS", "SPEEDAVG"):
        b, p = base.measures[name].mean(), policy.measures[name].mean()
        print(f"  {name:<12} {b:>10.1f} → {p:>10.1f}  ({100 * (p - b) / b:+.1f} %)")
    return 0
