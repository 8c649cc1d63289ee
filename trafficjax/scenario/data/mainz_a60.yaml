# CALIBRATED to the study's no-control run (Bhardwaj et al., Self-Regulating Cars, Table 1;
# trafficjax/data/study_table1.yaml) by:
#   trafficjax calibrate mainz_a60_estimated --to-measures trafficjax/data/study_table1.yaml --name mainz_a60 --fit VEHARR,VEHACT,DEMANDLATENT,TRAVTMAVG,DELAYAVG,DELAYLATENT --out trafficjax/scenario/data/mainz_a60.yaml
# Every number not listed below is the estimate of mainz_a60_estimated.yaml (read from the
# study's Vissim network; see the comments there for each link's position and source).
# Fitted (no-control column only; the SRC and SRC-TL columns are validation, never fitted):
#   capacity_trunk_100kmh: 904.24 (start 1200, bounds [900, 1900]: 2–3 s headway at 88–110 km/h (the study's desired speeds up to 3.2 km) ≈ 1,200–1,800 veh/h/lane)
#   capacity_trunk_55kmh_west: 1121.4 (start 1200, bounds [800, 1800]: 2–3 s headway at 50–60 km/h, design.md's 1,000–1,300 veh/h/lane widened both ways (2-lane trunk, 3.3–7.9 km))
#   capacity_trunk_55kmh_east: 1468.3 (start 1200, bounds [800, 1800]: as the west part (3–4-lane trunk after the A63, 7.9–13.4 km))
#   capacity_ramps: 846.92 (start 1200, bounds [700, 1800]: single-lane ramps at 35–60 km/h with 2–3 s headways)
#   capacity_bottleneck: 1271.7 (start 1000, bounds [600, 1280]: 15–25 km/h section; at 20 km/h a 2–3 s headway plus a 7.5 m vehicle gives ≈ 800–1,300 veh/h/lane (the top kept below ρ_J / 1.5 · 15 km/h, so the wave speed stays below 2 v_f))
#   speed_bottleneck: 24.874 (start 20, bounds [15, 25]: all vehicles drive 15–25 km/h on 13,381–13,797 m in the study's network)
#   speed_trunk_100kmh: 109.36 (start 100, bounds [88, 110]: the study's cars drive 88–110 km/h up to 3.2 km)
#   speed_trunk_55kmh: 59.945 (start 55, bounds [50, 60]: the study's cars drive 50–60 km/h from 3.2 km to the bottleneck)
#   jam_density: 206.42 (start 180, bounds [130, 210]: standstill spacing 4.8–7.7 m (cars and ~9 % heavy vehicles); design.md's 165–205 widened)
#   capacity_drop: 0.039359 (start 0.15, bounds [0.02, 0.35]: 2–35 % discharge drop at queued merges and bottlenecks (Zhang & Ioannou 2017; Srivastava & Geroliminis 2013))
#   critical_gap: 3.26 (start 2.5, bounds [1.5, 4]: freeway-merge critical gaps (Troutbeck & Brilon 1996, ch. 8))
#   follow_up_time: 1.5386 (start 1.5, bounds [1, 3]: follow-up times of merging drivers (Troutbeck & Brilon 1996, ch. 8))
#   ramp_priority_scale: 3.0454 (start 1, bounds [0.5, 5]: a factor on each on-ramp's merge share (today ∝ lanes × capacity, Daganzo 1995); Vissim's ramp vehicles force in at a queued merge, so their share can exceed the lane ratio)
#   demand_a60_a643: 4939.2 (start 4500, bounds [3000, 5000]: the study's A643 & A60 input range for 0–1,200 s)
#   demand_l419: 2987.6 (start 2750, bounds [1500, 3000]: the study's L419 input range)
#   demand_a63: 5850.7 (start 5500, bounds [4000, 6000]: the study's A63 Marienborn input range (B40 and A63 ramps together))
#   demand_hechtsheim: 3899.8 (start 3750, bounds [2500, 4000]: the study's Hechtsheim input range)
#   zero gradient throughout, left at the start: critical_gap, follow_up_time
# Fit (CTM, seed mean over the fit's seeds vs the study's mean):
#   VEHARR: 2117.3 vs 2227 (-4.9%)
#   VEHACT: 2057 vs 2085 (-1.3%)
#   DEMANDLATENT: 1742.7 vs 1722.8 (+1.2%)
#   TRAVTMAVG: 878.97 vs 780 (+12.7%)
#   DELAYAVG: 543.51 vs 571.42 (-4.9%)
#   DELAYLATENT: 1503.9 vs 1560.6 (-3.6%)
# Spread (stochastic_capacity): σ_Q 0.00424, σ_ε 0.02121 sized so that VEHARR's 5-seed std is 20.9 (study: ± 19)
# 150 Adam iterations, 99 s wall.
name: mainz_a60
description: 'A60 eastbound near Mainz, 13.8 km trunk (2 lanes, 3 after the A63 junction, 4 briefly at Hechtsheim)
  with seven on-ramp inputs from four approach roads. 12 super-segments: 7 on the trunk and 5 on the approaches.
  Study speeds (reproduction), estimated geometry.

  '
simulation:
  time_step_s: 5
  cell_length_m: 200
  control_interval_s: 60
  horizon_s: 2500
link_defaults:
  lanes: 2
  free_speed_kmh: 55
  capacity_vphpl: 1200
  jam_density_vpkmpl: 180
links:
- id: t01_west
  length_m: 1919
  free_speed_kmh: 109.36
  capacity_vphpl: 904.2
  jam_density_vpkmpl: 206.4
- id: t02_w1_w2
  length_m: 1340
  free_speed_kmh: 109.36
  capacity_vphpl: 904.2
  jam_density_vpkmpl: 206.4
- id: t03_w2
  length_m: 318
  capacity_vphpl: 1121.4
  free_speed_kmh: 59.94
  jam_density_vpkmpl: 206.4
- id: t04_finthen
  length_m: 2749
  capacity_vphpl: 1121.4
  free_speed_kmh: 59.94
  jam_density_vpkmpl: 206.4
- id: t05_lerchenberg
  length_m: 1185
  capacity_vphpl: 1121.4
  free_speed_kmh: 59.94
  jam_density_vpkmpl: 206.4
- id: t06_w4
  length_m: 405
  capacity_vphpl: 1121.4
  free_speed_kmh: 59.94
  jam_density_vpkmpl: 206.4
- id: t07_mainz_sued
  length_m: 2367
  lanes: 3
  capacity_vphpl: 1468.3
  free_speed_kmh: 59.94
  jam_density_vpkmpl: 206.4
- id: t08_hechtsheim_w
  length_m: 889
  lanes: 3
  capacity_vphpl: 1468.3
  free_speed_kmh: 59.94
  jam_density_vpkmpl: 206.4
- id: t09_widening
  length_m: 527
  lanes: 4
  capacity_vphpl: 1468.3
  free_speed_kmh: 59.94
  jam_density_vpkmpl: 206.4
- id: t10_hechtsheim_o
  length_m: 894
  lanes: 4
  capacity_vphpl: 1468.3
  free_speed_kmh: 59.94
  jam_density_vpkmpl: 206.4
- id: t11_lane_drop
  length_m: 788
  lanes: 3
  capacity_vphpl: 1468.3
  free_speed_kmh: 59.94
  jam_density_vpkmpl: 206.4
- id: t12_bottleneck
  length_m: 440
  lanes: 3
  free_speed_kmh: 24.87
  capacity_vphpl: 1271.7
  jam_density_vpkmpl: 206.4
- id: r_w1_a643
  length_m: 1300
  lanes: 1
  free_speed_kmh: 60
  capacity_vphpl: 846.9
  jam_density_vpkmpl: 206.4
- id: r_w2_l419_loop
  length_m: 1100
  lanes: 1
  free_speed_kmh: 60
  capacity_vphpl: 846.9
  jam_density_vpkmpl: 206.4
- id: r_w2_l419_direct
  length_m: 1100
  lanes: 1
  free_speed_kmh: 60
  capacity_vphpl: 846.9
  jam_density_vpkmpl: 206.4
- id: r_w4_b40
  length_m: 900
  lanes: 1
  free_speed_kmh: 60
  capacity_vphpl: 846.9
  jam_density_vpkmpl: 206.4
- id: r_w4_a63
  length_m: 2200
  lanes: 1
  free_speed_kmh: 60
  capacity_vphpl: 846.9
  jam_density_vpkmpl: 206.4
- id: r_w6_input_a
  length_m: 200
  lanes: 1
  free_speed_kmh: 60
  capacity_vphpl: 846.9
  jam_density_vpkmpl: 206.4
- id: r_w6_input_b
  length_m: 200
  lanes: 1
  free_speed_kmh: 60
  capacity_vphpl: 846.9
  jam_density_vpkmpl: 206.4
- id: r_w6_ramp
  length_m: 500
  lanes: 1
  free_speed_kmh: 60
  capacity_vphpl: 846.9
  jam_density_vpkmpl: 206.4
nodes:
- from: [t01_west, r_w1_a643]
  to: [t02_w1_w2]
  minor: r_w1_a643
  priorities: [0.3964, 0.6036]
- from: [t02_w1_w2, r_w2_l419_loop]
  to: [t03_w2]
  minor: r_w2_l419_loop
  priorities: [0.3964, 0.6036]
- from: [t03_w2, r_w2_l419_direct]
  to: [t04_finthen]
  minor: r_w2_l419_direct
  priorities: [0.3964, 0.6036]
- from: [t04_finthen]
  to: [t05_lerchenberg]
- from: [t05_lerchenberg, r_w4_b40]
  to: [t06_w4]
  minor: r_w4_b40
  priorities: [0.3964, 0.6036]
- from: [t06_w4, r_w4_a63]
  to: [t07_mainz_sued]
  minor: r_w4_a63
  priorities: [0.3964, 0.6036]
- from: [t07_mainz_sued]
  to: [t08_hechtsheim_w]
- from: [t08_hechtsheim_w]
  to: [t09_widening]
- from: [r_w6_input_a, r_w6_input_b]
  to: [r_w6_ramp]
  priorities: [0.5, 0.5]
- from: [t09_widening, r_w6_ramp]
  to: [t10_hechtsheim_o]
  minor: r_w6_ramp
  priorities: [0.5677, 0.4323]
- from: [t10_hechtsheim_o]
  to: [t11_lane_drop]
- from: [t11_lane_drop]
  to: [t12_bottleneck]
origins:
- id: a60_west
  link: t01_west
- id: a643
  link: r_w1_a643
- id: l419_loop
  link: r_w2_l419_loop
- id: l419_direct
  link: r_w2_l419_direct
- id: b40
  link: r_w4_b40
- id: a63_marienborn
  link: r_w4_a63
- id: hechtsheim_a
  link: r_w6_input_a
- id: hechtsheim_b
  link: r_w6_input_b
destinations:
- link: t12_bottleneck
merge:
  gap_acceptance:
    enabled: true
    model: harders
    critical_gap_s: 3.26
    follow_up_s: 1.5386
  capacity_drop:
    enabled: true
    epsilon: 0.0394
signals: [r_w1_a643, r_w2_l419_loop, r_w2_l419_direct, r_w4_b40, r_w4_a63, r_w6_ramp]
super_segments:
- id: s01_west
  links: [t01_west]
- id: s02_w1_w2
  links: [t02_w1_w2, t03_w2]
- id: s03_finthen
  links: [t04_finthen]
- id: s04_lerchenberg
  links: [t05_lerchenberg, t06_w4]
- id: s05_mainz_sued
  links: [t07_mainz_sued]
- id: s06_hechtsheim
  links: [t08_hechtsheim_w, t09_widening, t10_hechtsheim_o]
- id: s07_bottleneck
  links: [t11_lane_drop, t12_bottleneck]
- id: s08_a643
  links: [r_w1_a643]
- id: s09_l419
  links: [r_w2_l419_loop, r_w2_l419_direct]
- id: s10_b40
  links: [r_w4_b40]
- id: s11_a63
  links: [r_w4_a63]
- id: s12_hechtsheim
  links: [r_w6_input_a, r_w6_input_b, r_w6_ramp]
demand:
  default: high
  patterns:
    high:
      a60_west: [[0, 2469.6], [1200, 2469.6], [1201, 0]]
      a643: [[0, 2469.6], [1200, 2469.6], [1201, 0]]
      l419_loop: [[0, 1493.8], [1200, 1493.8], [1201, 0]]
      l419_direct: [[0, 1493.8], [1200, 1493.8], [1201, 0]]
      b40: [[0, 2925.3], [1200, 2925.3], [1201, 0]]
      a63_marienborn: [[0, 2925.3], [1200, 2925.3], [1201, 0]]
      hechtsheim_a: [[0, 1949.9], [1200, 1949.9], [1201, 0]]
      hechtsheim_b: [[0, 1949.9], [1200, 1949.9], [1201, 0]]
    high_alt:
      a60_west: [[0, [2250, 2500]], [600, [2250, 2500]], [1200, [1500, 1750]], [1201, 0]]
      a643: [[0, [2250, 2500]], [600, [2250, 2500]], [1200, [1500, 1750]], [1201, 0]]
      l419_loop: [[0, [750, 1000]], [600, [1250, 1500]], [1200, [1250, 1500]], [1201, 0]]
      l419_direct: [[0, [750, 1000]], [600, [1250, 1500]], [1200, [1250, 1500]], [1201, 0]]
      b40: [[0, [2750, 3000]], [600, [2750, 3000]], [1200, [2000, 2250]], [1201, 0]]
      a63_marienborn: [[0, [2750, 3000]], [600, [2750, 3000]], [1200, [2000, 2250]], [1201, 0]]
      hechtsheim_a: [[0, [1250, 1500]], [600, [1750, 2000]], [1200, [1750, 2000]], [1201, 0]]
      hechtsheim_b: [[0, [1250, 1500]], [600, [1750, 2000]], [1200, [1750, 2000]], [1201, 0]]
    low:
      a60_west: [[0, [1500, 1750]], [1200, [1500, 1750]], [1201, 0]]
      a643: [[0, [1500, 1750]], [1200, [1500, 1750]], [1201, 0]]
      l419_loop: [[0, [750, 1000]], [1200, [750, 1000]], [1201, 0]]
      l419_direct: [[0, [750, 1000]], [1200, [750, 1000]], [1201, 0]]
      b40: [[0, [2000, 2250]], [1200, [2000, 2250]], [1201, 0]]
      a63_marienborn: [[0, [2000, 2250]], [1200, [2000, 2250]], [1201, 0]]
      hechtsheim_a: [[0, [1250, 1500]], [1200, [1250, 1500]], [1201, 0]]
      hechtsheim_b: [[0, [1250, 1500]], [1200, [1250, 1500]], [1201, 0]]
stochastic_capacity:
  enabled: true
  capacity_cv: 0.00424
  drop_cv: 0.02121
sumo:
  tau_link: t12_bottleneck
