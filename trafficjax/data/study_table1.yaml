# The study's Table 1: Bhardwaj et al., "Self-Regulating Cars" (NeurIPS 2025 preprint), PTV Vissim
# on its Mainz A60 network (Mainz20base.inpx), 5 random seeds, 2,500 s per run: mean and standard
# deviation over seeds of each network measure, for no control, SRC and SRC-TL (the study's
# signal-baseline columns are not used by trafficjax and are left out).
# Converted to trafficjax's units (docs/metrics.md): DISTTOT 10^3 km -> veh·km (x 1000), STOPSTOT
# 10^3 stops -> stops, DELAYTOT / DELAYSTOPTOT / DELAYLATENT 10^6 s -> veh·h (x 277.78), TRAVTMAVG
# 10^3 s/veh -> s/veh; the others as printed. Vissim's delay is against each vehicle's desired
# speed (Table 1, footnote 1), i.e. trafficjax's DELAYTOT / DELAYAVG; EMISSIONSCO2 is g per
# vehicle-metre normalised for latent demand; STOPSAVG / STOPSTOT count Vissim's stops (not
# comparable with trafficjax's queue-entry proxy, docs/metrics.md).
# Used by `trafficjax calibrate --to-measures` (the no_control column only: the controller columns
# are validation, never fitted) and by the side-by-side tables of `reproduce` and `compare`.
source: Bhardwaj et al., Self-Regulating Cars, NeurIPS 2025 preprint, Table 1
table1:
  no_control:  # no control: [mean, std]
    VEHARR: [2227, 19]
    VEHACT: [2085, 38]
    DEMANDLATENT: [1722.8, 43.73]
    DISTTOT: [12300, 315]
    SPEEDAVG: [13.16, 0.42]
    TRAVTMAVG: [780, 7]
    DELAYAVG: [571.42, 6.5]
    DELAYTOT: [684.444, 10.8333]
    DELAYSTOPAVG: [226.26, 7.31]
    DELAYSTOPTOT: [271.111, 9.44444]
    DELAYLATENT: [1560.56, 29.7222]
    STOPSAVG: [15.17, 0.34]
    STOPSTOT: [65425, 1711]
    EMISSIONSCO2: [0.525, 0.013]
  src:  # SRC: [mean, std]
    VEHARR: [2337.8, 16.42]
    VEHACT: [2150, 27.23]
    DEMANDLATENT: [1547.8, 35.074]
    DISTTOT: [13078, 99]
    SPEEDAVG: [13.23, 0.16]
    TRAVTMAVG: [793, 9]
    DELAYAVG: [527.2, 9.46]
    DELAYTOT: [657.222, 10.8333]
    DELAYSTOPAVG: [306.05, 11.33]
    DELAYSTOPTOT: [381.389, 14.1667]
    DELAYLATENT: [1481.67, 26.9444]
    STOPSAVG: [15.94, 0.96]
    STOPSTOT: [71552, 4165]
    EMISSIONSCO2: [0.53, 0.005]
  src_tl:  # SRC-TL: [mean, std]
    VEHARR: [2291.6, 33.78]
    VEHACT: [2100.2, 14.92]
    DEMANDLATENT: [1643.8, 57.45]
    DISTTOT: [12467, 65]
    SPEEDAVG: [13.06, 0.06]
    TRAVTMAVG: [783, 6]
    DELAYAVG: [499.36, 7.96]
    DELAYTOT: [609.167, 8.33333]
    DELAYSTOPAVG: [251.93, 12.38]
    DELAYSTOPTOT: [307.222, 15]
    DELAYLATENT: [1530.83, 32.5]
    STOPSAVG: [14.51, 0.32]
    STOPSTOT: [63723, 1400]
    EMISSIONSCO2: [0.526, 0.003]
