# docs/rl.md's replay-DQN / PQN table as one sweep: each learner/reward variant (a case) × 3
# training seeds; every trial trains with `trafficjax train` into <trial>/policy (a checkpoint
# for dqn:PATH) and is evaluated with `trafficjax evaluate` against no control on 5 seeds.
#   trafficjax sweep examples/sweeps/rl_table.yaml --out results/sweeps/rl_table
# Cost: 7 cases x 3 seeds = 21 trials of 21-96 s; 21 min on a quiet 2-core machine (docs/sweeps.md).
name: rl_table
job: train
args:                      # options of `trafficjax train`
  scenario: mainz_a60
  regime: src
  recipe: study            # each case sets the learner and reward it differs in
  envs: 128
  episodes: 30
evaluate:                  # options of `trafficjax evaluate`
  seeds: 5
search:
  cases:
    - {reward: study, updates: 1}
    - {reward: study, updates: 16}
    - {reward: throughput, updates: 8}
    - {reward: throughput, updates: 16}
    - {reward: throughput, updates: 16, vdn: true}
    - {reward: throughput, vdn: true, algorithm: pqn, envs: 1024}
    - {reward: study, algorithm: pqn, envs: 1024}
  grid:
    seed: [0, 1, 2]
trial:
  cpus: 2                  # the environments of each step are split over 2 JAX devices
  retries: 1               # a retried trial continues from its last checkpoint (train --resume)
metric: VEHARR_change_pct
