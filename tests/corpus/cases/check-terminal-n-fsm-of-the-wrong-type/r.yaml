name: corpus
fs: 10000
stages:
  model:
    kind: fsm-model
    source: paper-fsm
  pi:
    kind: synth-pi
    model: model
    options: {method: given, kp: 0.0052, ki: 23.0}
  header:
    kind: export
    artefact: pi
  sim:
    kind: simulate
    model: model
    controller: pi
  report:
    kind: report
    simulations: [sim]
  gm:
    kind: identify-gimbal
    logs: [log.csv]
  cascade:
    kind: synth-cascade
    model: gm
  term:
    kind: simulate-terminal
    model: model
    controller: pi
    cascade: cascade
    options: {n_fsm: two}
