# An 8-trial sweep for the tests (tests/test_sweep.py): two PI crossovers times four units drawn around the
# paper plant, each simulated on its own unit; the summary gathers margins and errors over the trials.
name: small-sweep
fs: 10000
sweep:
  seed: 3
  trials: 4
  matrix:
    crossover: [80, 120]
stages:
  model:
    kind: fsm-model
    source: paper-fsm
  unit:
    kind: fsm-unit
    source: paper-fsm
    options: {seed: "${seed}"}
  pi:
    kind: synth-pi
    model: model
    options: {method: target, phase_margin: 60, crossover_hz: "${crossover}"}
  sim:
    kind: simulate
    model: model
    controller: pi
    truth: unit
    options: {label: "pi ${crossover} Hz", duration: 1.0}
  summary:
    kind: summary
    fields:
      gm: {from: sim, field: gain_margin_db, worse: low, budget: 6}
      pm: {from: sim, field: phase_margin_deg, worse: low}
      scanning: sim.scanning_rms_urad
      rise: sim.rise_time_s
