# A 2-trial simulate sweep that finishes in seconds: a first try, and the CI smoke test.
#   trafficjax sweep examples/sweeps/smoke.yaml --out results/sweeps/smoke
name: smoke
job: simulate
args:                 # options of `trafficjax simulate` shared by every trial
  scenario: single_segment
  seeds: 4
  horizon: 600
search:
  grid:               # one trial per value (per combination with several options)
    controller: [no-control, "fixed-speed:60"]
trial:
  cpus: 1
  retries: 1
metric: VEHARR
