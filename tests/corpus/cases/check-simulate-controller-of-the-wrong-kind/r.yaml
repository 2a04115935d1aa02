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
    controller: model
  report:
    kind: report
    simulations: [sim]
