# A fleet study (issue #14): N FSM units off the line, drawn around the paper plant (modes +-10 %,
# damping +-30 %, Bouc-Wen alpha, beta, gamma +-20 %, gain +-10 %), each identified from its own simulated
# commissioning logs. Two designs: one mu controller for the whole fleet (the identified spread as its input
# uncertainty, apt_design.synth.fleet) and one mu controller per unit (the paper's weights). Both are run on
# every true unit: the closed loop (margins, step, scanning, pointing) and the terminal on the paper's gimbal.
# apt-run recipes/fleet.yaml --out out/fleet [--jobs N | --scheduler tcp://HOST:PORT]
name: fleet
fs: 10000
sweep:
  seed: 14
  trials: 50          # units; each is one trial, in OUT/trials/<id>
stages:
  unit:               # the true unit: what the fleet's mirrors are, unknown to the designs
    kind: fsm-unit
    source: paper-fsm
    options: {seed: "${seed}", mode_freq: 0.10, damping: 0.30, hysteresis: 0.20, gain: 0.10}
  unit_logs:          # its commissioning campaign: chirp, multisine, two large sines, 0.05 urad noise
    kind: generate-logs
    model: unit
    options: {seed: "${seed}", noise: 0.05}
  unit_model:
    kind: identify-fsm
    logs_from: unit_logs
  unit_mu:            # the per-unit alternative: the main recipe's mu design on the unit's own model
    kind: synth-mu
    model: unit_model
    weights: paper-sim
    options: {design_scale: 2.0e-4, design_delay: true, max_iter: 6}
  fleet_mu:           # one controller for all: designed once on the nominal unit, robust to the spread
    kind: synth-fleet
    models: unit_model
    options: {cover: 1.2, design_scale: 2.0e-4, design_delay: true, max_iter: 6}
  gimbal_model:
    kind: identify-gimbal
    logs: [../data/gimbal_az_steps.npz, ../data/gimbal_az_velocity.npz, ../data/gimbal_az_presliding.npz,
           ../data/gimbal_el_steps.npz, ../data/gimbal_el_velocity.npz, ../data/gimbal_el_presliding.npz]
  cascade:
    kind: synth-cascade
    model: gimbal_model
  composite_fleet:    # the default series law (identified Bouc-Wen inverse, shaping auto) around each
    kind: composite   # feedback, on the unit's own identified model
    model: unit_model
    controller: fleet_mu
  composite_unit:
    kind: composite
    model: unit_model
    controller: unit_mu
  sim_fleet:
    kind: simulate
    model: unit_model
    controller: fleet_mu
    truth: unit
    options: {label: fleet}
  sim_unit:
    kind: simulate
    model: unit_model
    controller: unit_mu
    truth: unit
    options: {label: per-unit}
  sim_composite_fleet:
    kind: simulate
    model: unit_model
    controller: composite_fleet
    truth: unit
    options: {label: fleet + series law}
  sim_composite_unit:
    kind: simulate
    model: unit_model
    controller: composite_unit
    truth: unit
    options: {label: per-unit + series law}
  terminal_fleet:
    kind: simulate-terminal
    model: unit_model
    controller: composite_fleet
    cascade: cascade
    truth: unit
    options: {label: fleet, n_fsm: [1], coupling: 0.0}
  terminal_unit:
    kind: simulate-terminal
    model: unit_model
    controller: composite_unit
    cascade: cascade
    truth: unit
    options: {label: per-unit, n_fsm: [1], coupling: 0.0}
  fleet_summary:      # budgets: #13's margins with the delay, the paper's composite errors (0.29 / 0.37 urad)
    kind: summary
    options: {title: "fleet of units: one robust controller against one per unit"}
    fields:
      GM fleet (dB): {from: sim_fleet, field: gain_margin_db, worse: low, budget: 4}
      GM per-unit (dB): {from: sim_unit, field: gain_margin_db, worse: low, budget: 4}
      PM fleet (deg): {from: sim_fleet, field: phase_margin_deg, worse: low, budget: 45}
      PM per-unit (deg): {from: sim_unit, field: phase_margin_deg, worse: low, budget: 45}
      scanning, mu fleet (urad): {from: sim_fleet, field: scanning_rms_urad}
      scanning, mu per-unit (urad): {from: sim_unit, field: scanning_rms_urad}
      scanning, composite fleet (urad): {from: sim_composite_fleet, field: scanning_rms_urad, budget: 0.29}
      scanning, composite per-unit (urad): {from: sim_composite_unit, field: scanning_rms_urad, budget: 0.29}
      pointing, composite fleet (urad): {from: sim_composite_fleet, field: pointing_rms_urad, budget: 0.37}
      pointing, composite per-unit (urad): {from: sim_composite_unit, field: pointing_rms_urad, budget: 0.37}
      overshoot, composite fleet (%): {from: sim_composite_fleet, field: overshoot_pct, budget: 5}
      overshoot, composite per-unit (%): {from: sim_composite_unit, field: overshoot_pct, budget: 5}
      terminal scanning, fleet (urad): {from: terminal_fleet, field: rms_urad.scanning.1.0}
      terminal scanning, per-unit (urad): {from: terminal_unit, field: rms_urad.scanning.1.0}
  report:
    kind: report
    summaries: [fleet_summary]
