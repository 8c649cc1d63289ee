# Mainz A60 corridor, eastbound, UNCALIBRATED ESTIMATE (mainz_a60.yaml is this file calibrated
# to the study's no-control measures by `trafficjax calibrate`, docs/calibration.md).
# The study's own network (Vissim `Mainz20base.inpx`, MIT licence), read into links along the
# trunk. ALL POSITIONS, LENGTHS AND FD PARAMETERS ARE ESTIMATES:
# positions are read from the Vissim network (metres from the trunk's upstream end), junction
# names are our identification, and capacities follow the study's 2–3 s car-following headway
# (≈ 1,200 veh/h/lane; jam density ≈ 180 veh/km/lane). Speeds are the study's (not the signed
# 100 km/h): 100 km/h up to ~3.2 km, 55 km/h after, ramps 60 km/h, and the final
# 13,381–13,821 m section runs at 20 km/h (all vehicles 15–25 km/h in the study: the bottleneck).
# On-ramps without demand in the study's layout (W3 Lerchenberg, W5 Hechtsheim-West, W7 B9 and
# Laubenheim) are left out: with no demand they only add junctions. Diverges carry turning
# fraction 0 in the study and are omitted likewise.
name: mainz_a60_estimated
description: >
  A60 eastbound near Mainz, 13.8 km trunk (2 lanes, 3 after the A63 junction, 4 briefly at
  Hechtsheim) with seven on-ramp inputs from four approach roads. 12 super-segments: 7 on the
  trunk and 5 on the approaches. Study speeds (reproduction), estimated geometry.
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
  # trunk, upstream to downstream (start–end positions in m)
  - {id: t01_west, length_m: 1919, free_speed_kmh: 100}        # 0–1,919: A60 from the west
  - {id: t02_w1_w2, length_m: 1340, free_speed_kmh: 100}       # 1,919–3,259: after W1 Dreieck Mainz
  - {id: t03_w2, length_m: 318}                                 # 3,259–3,577: between the two L419 merges
  - {id: t04_finthen, length_m: 2749}                           # 3,577–6,326
  - {id: t05_lerchenberg, length_m: 1185}                       # 6,326–7,511
  - {id: t06_w4, length_m: 405}                                 # 7,511–7,916: between B40 and A63 merges
  - {id: t07_mainz_sued, length_m: 2367, lanes: 3}              # 7,916–10,283: lane gain with the A63
  - {id: t08_hechtsheim_w, length_m: 889, lanes: 3}             # 10,283–11,172
  - {id: t09_widening, length_m: 527, lanes: 4}                 # 11,172–11,699: 3 → 4 lanes
  - {id: t10_hechtsheim_o, length_m: 894, lanes: 4}             # 11,699–12,593: after W6
  - {id: t11_lane_drop, length_m: 788, lanes: 3}                # 12,593–13,381: 4 → 3 lanes
  - {id: t12_bottleneck, length_m: 440, lanes: 3, free_speed_kmh: 20, capacity_vphpl: 1000}  # 13,381–13,821
  # approach roads (1 lane, 60 km/h), named by the junction they join
  - {id: r_w1_a643, length_m: 1300, lanes: 1, free_speed_kmh: 60}
  - {id: r_w2_l419_loop, length_m: 1100, lanes: 1, free_speed_kmh: 60}
  - {id: r_w2_l419_direct, length_m: 1100, lanes: 1, free_speed_kmh: 60}
  - {id: r_w4_b40, length_m: 900, lanes: 1, free_speed_kmh: 60}
  - {id: r_w4_a63, length_m: 2200, lanes: 1, free_speed_kmh: 60}
  - {id: r_w6_input_a, length_m: 200, lanes: 1, free_speed_kmh: 60}  # two inputs share one ramp lane
  - {id: r_w6_input_b, length_m: 200, lanes: 1, free_speed_kmh: 60}
  - {id: r_w6_ramp, length_m: 500, lanes: 1, free_speed_kmh: 60}
nodes:
  - {from: [t01_west, r_w1_a643], to: [t02_w1_w2], minor: r_w1_a643}
  - {from: [t02_w1_w2, r_w2_l419_loop], to: [t03_w2], minor: r_w2_l419_loop}
  - {from: [t03_w2, r_w2_l419_direct], to: [t04_finthen], minor: r_w2_l419_direct}
  - {from: [t04_finthen], to: [t05_lerchenberg]}
  - {from: [t05_lerchenberg, r_w4_b40], to: [t06_w4], minor: r_w4_b40}
  - {from: [t06_w4, r_w4_a63], to: [t07_mainz_sued], minor: r_w4_a63}
  - {from: [t07_mainz_sued], to: [t08_hechtsheim_w]}
  - {from: [t08_hechtsheim_w], to: [t09_widening]}
  - {from: [r_w6_input_a, r_w6_input_b], to: [r_w6_ramp], priorities: [0.5, 0.5]}
  - {from: [t09_widening, r_w6_ramp], to: [t10_hechtsheim_o], minor: r_w6_ramp}
  - {from: [t10_hechtsheim_o], to: [t11_lane_drop]}
  - {from: [t11_lane_drop], to: [t12_bottleneck]}
origins:
  - {id: a60_west, link: t01_west}
  - {id: a643, link: r_w1_a643}
  - {id: l419_loop, link: r_w2_l419_loop}
  - {id: l419_direct, link: r_w2_l419_direct}
  - {id: b40, link: r_w4_b40}
  - {id: a63_marienborn, link: r_w4_a63}
  - {id: hechtsheim_a, link: r_w6_input_a}
  - {id: hechtsheim_b, link: r_w6_input_b}
destinations:
  - {link: t12_bottleneck}
merge:
  gap_acceptance: {enabled: true, model: harders, critical_gap_s: 2.5, follow_up_s: 1.5}
  capacity_drop: {enabled: true, epsilon: 0.15}
signals: [r_w1_a643, r_w2_l419_loop, r_w2_l419_direct, r_w4_b40, r_w4_a63, r_w6_ramp]
super_segments:
  - {id: s01_west, links: [t01_west]}
  - {id: s02_w1_w2, links: [t02_w1_w2, t03_w2]}
  - {id: s03_finthen, links: [t04_finthen]}
  - {id: s04_lerchenberg, links: [t05_lerchenberg, t06_w4]}
  - {id: s05_mainz_sued, links: [t07_mainz_sued]}
  - {id: s06_hechtsheim, links: [t08_hechtsheim_w, t09_widening, t10_hechtsheim_o]}
  - {id: s07_bottleneck, links: [t11_lane_drop, t12_bottleneck]}
  - {id: s08_a643, links: [r_w1_a643]}
  - {id: s09_l419, links: [r_w2_l419_loop, r_w2_l419_direct]}
  - {id: s10_b40, links: [r_w4_b40]}
  - {id: s11_a63, links: [r_w4_a63]}
  - {id: s12_hechtsheim, links: [r_w6_input_a, r_w6_input_b, r_w6_ramp]}
# The study's four demand groups, each split evenly over its inputs (veh/h per input):
# A643 & A60 3,000–5,000; L419 1,500–3,000; A63 (+B40) 4,000–6,000; Hechtsheim 2,500–4,000.
# Inputs load for 0–1,200 s, then no new demand until 2,500 s (the study's base layout).
demand:
  default: high
  patterns:
    high:
      a60_west: [[0, [2000, 2500]], [1200, [2000, 2500]], [1201, 0]]
      a643: [[0, [2000, 2500]], [1200, [2000, 2500]], [1201, 0]]
      l419_loop: [[0, [1250, 1500]], [1200, [1250, 1500]], [1201, 0]]
      l419_direct: [[0, [1250, 1500]], [1200, [1250, 1500]], [1201, 0]]
      b40: [[0, [2500, 3000]], [1200, [2500, 3000]], [1201, 0]]
      a63_marienborn: [[0, [2500, 3000]], [1200, [2500, 3000]], [1201, 0]]
      hechtsheim_a: [[0, [1750, 2000]], [1200, [1750, 2000]], [1201, 0]]
      hechtsheim_b: [[0, [1750, 2000]], [1200, [1750, 2000]], [1201, 0]]
    # A different high-demand shape (for SRC-TL's evaluation): the west and A63 groups peak
    # early, L419 and Hechtsheim late; every group stays inside the study's ranges.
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

# SUMO's one vehicle type takes its headway from the exit bottleneck's FD, the section that sets
# the corridor's throughput (docs/sumo.md). Here it is also the lowest per-lane capacity; after
# calibration (mainz_a60.yaml) a ramp is, whose τ would cut the mainline's capacity in SUMO by 40 %.
sumo:
  tau_link: t12_bottleneck
