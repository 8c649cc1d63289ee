# Free parameters of the mainz_a60 calibration to the study's no-control measures
# (`trafficjax calibrate`), with physically plausible bounds and where they come from.
# The study: Bhardwaj et al., "Self-Regulating Cars" (NeurIPS 2025 preprint), Vissim network
# Mainz20base.inpx; its car-following headway is 2–3 s, so lane capacities are low.
parameters:
  - name: capacity_trunk_100kmh
    kind: capacity_vphpl
    links: [t01_west, t02_w1_w2]
    bounds: [900, 1900]
    why: 2–3 s headway at 88–110 km/h (the study's desired speeds up to 3.2 km) ≈ 1,200–1,800 veh/h/lane
  - name: capacity_trunk_55kmh_west
    kind: capacity_vphpl
    links: [t03_w2, t04_finthen, t05_lerchenberg, t06_w4]
    bounds: [800, 1800]
    why: 2–3 s headway at 50–60 km/h, design.md's 1,000–1,300 veh/h/lane widened both ways (2-lane trunk, 3.3–7.9 km)
  - name: capacity_trunk_55kmh_east
    kind: capacity_vphpl
    links: [t07_mainz_sued, t08_hechtsheim_w, t09_widening, t10_hechtsheim_o, t11_lane_drop]
    bounds: [800, 1800]
    why: as the west part (3–4-lane trunk after the A63, 7.9–13.4 km)
  - name: capacity_ramps
    kind: capacity_vphpl
    links: [r_w1_a643, r_w2_l419_loop, r_w2_l419_direct, r_w4_b40, r_w4_a63, r_w6_input_a, r_w6_input_b, r_w6_ramp]
    bounds: [700, 1800]
    why: single-lane ramps at 35–60 km/h with 2–3 s headways
  - name: capacity_bottleneck
    kind: capacity_vphpl
    links: [t12_bottleneck]
    bounds: [600, 1280]
    why: 15–25 km/h section; at 20 km/h a 2–3 s headway plus a 7.5 m vehicle gives ≈ 800–1,300 veh/h/lane (the top kept below ρ_J / 1.5 · 15 km/h, so the wave speed stays below 2 v_f)
  - name: speed_bottleneck
    kind: free_speed_kmh
    links: [t12_bottleneck]
    bounds: [15, 25]
    why: all vehicles drive 15–25 km/h on 13,381–13,797 m in the study's network
  - name: speed_trunk_100kmh
    kind: free_speed_kmh
    links: [t01_west, t02_w1_w2]
    bounds: [88, 110]
    why: the study's cars drive 88–110 km/h up to 3.2 km
  - name: speed_trunk_55kmh
    kind: free_speed_kmh
    links: [t03_w2, t04_finthen, t05_lerchenberg, t06_w4, t07_mainz_sued, t08_hechtsheim_w, t09_widening, t10_hechtsheim_o, t11_lane_drop]
    bounds: [50, 60]
    why: the study's cars drive 50–60 km/h from 3.2 km to the bottleneck
  - name: jam_density
    kind: jam_density_vpkmpl
    links: [t01_west, t02_w1_w2, t03_w2, t04_finthen, t05_lerchenberg, t06_w4, t07_mainz_sued, t08_hechtsheim_w, t09_widening, t10_hechtsheim_o, t11_lane_drop, t12_bottleneck, r_w1_a643, r_w2_l419_loop, r_w2_l419_direct, r_w4_b40, r_w4_a63, r_w6_input_a, r_w6_input_b, r_w6_ramp]
    bounds: [130, 210]
    why: standstill spacing 4.8–7.7 m (cars and ~9 % heavy vehicles); design.md's 165–205 widened
  - name: capacity_drop
    kind: drop_epsilon
    bounds: [0.02, 0.35]
    why: 2–35 % discharge drop at queued merges and bottlenecks (Zhang & Ioannou 2017; Srivastava & Geroliminis 2013)
  - name: critical_gap
    kind: critical_gap_s
    bounds: [1.5, 4.0]
    why: freeway-merge critical gaps (Troutbeck & Brilon 1996, ch. 8)
  - name: follow_up_time
    kind: follow_up_s
    bounds: [1.0, 3.0]
    why: follow-up times of merging drivers (Troutbeck & Brilon 1996, ch. 8)
  - name: ramp_priority_scale
    kind: minor_priority_scale
    bounds: [0.5, 5.0]
    why: a factor on each on-ramp's merge share (today ∝ lanes × capacity, Daganzo 1995); Vissim's ramp vehicles force in at a queued merge, so their share can exceed the lane ratio
  - name: demand_a60_a643
    kind: demand_vph
    origins: [a60_west, a643]
    bounds: [3000, 5000]
    why: the study's A643 & A60 input range for 0–1,200 s
  - name: demand_l419
    kind: demand_vph
    origins: [l419_loop, l419_direct]
    bounds: [1500, 3000]
    why: the study's L419 input range
  - name: demand_a63
    kind: demand_vph
    origins: [b40, a63_marienborn]
    bounds: [4000, 6000]
    why: the study's A63 Marienborn input range (B40 and A63 ramps together)
  - name: demand_hechtsheim
    kind: demand_vph
    origins: [hechtsheim_a, hechtsheim_b]
    bounds: [2500, 4000]
    why: the study's Hechtsheim input range
