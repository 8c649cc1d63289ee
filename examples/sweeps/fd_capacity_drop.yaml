# A fundamental-diagram study: the merge capacity drop (Zhang & Ioannou 2017's epsilon) x the
# backward wave speed of every link, without control, on mainz_a60_estimated (the calibrated
# mainz_a60 gives each link its own jam density, which a link_defaults wave speed cannot
# replace: the sweep refuses such a field). `scenario.*` options set a field of the scenario
# file (null removes it: the wave speed replaces the jam density).
#   trafficjax sweep examples/sweeps/fd_capacity_drop.yaml --out results/sweeps/fd
name: fd_capacity_drop
job: simulate
args:
  scenario: mainz_a60_estimated
  seeds: 5
  scenario.link_defaults.jam_density_vpkmpl: null
search:
  grid:
    scenario.merge.capacity_drop.epsilon: [0.0, 0.05, 0.1, 0.15, 0.2]
    scenario.link_defaults.wave_speed_kmh: [8.0, 10.0, 12.0]
trial:
  cpus: 1
metric: DELAYAVG            # VEHARR moves with epsilon only: a queued bottleneck discharges (1 - eps)·Q, whatever w
