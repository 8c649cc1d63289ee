# The compliance ablation (the study's Table 2) as a grid: a speed-limit controller evaluated
# when only a share of drivers obeys, under each demand pattern of mainz_a60. For a trained
# policy set `controller: dqn:results/sweeps/rl_table/<trial>/policy`.
#   trafficjax sweep examples/sweeps/compliance_ablation.yaml --out results/sweeps/compliance
name: compliance_ablation
job: simulate
args:                      # options of `trafficjax simulate`
  scenario: mainz_a60
  controller: mtfc
  seeds: 5
search:
  grid:
    compliance: [0.25, 0.5, 0.75, 1.0]
    demand: [high, high_alt, low]
trial:
  cpus: 1
metric: DELAYAVG
