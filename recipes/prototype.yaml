# The prototype's parameters (docs/physics.md, Sec. VI): its FSM as printed (GL and Bouc-Wen), the LS-SVM inverse
# trained on simulated logs of it (data/prototype/, made by data/regenerate.sh), the composite controller with
# the prototype's weights, and the Table II signals. The prototype gimbal's parameters are not given: the
# simulation gimbal (identified from the shipped logs) is used.
name: prototype
fs: 10000
stages:
  fsm_model:
    kind: fsm-model
    source: prototype-fsm
  # the prototype identified as a user would, from its logs, compared with the printed model in the report
  fsm_identified:
    kind: identify-fsm
    logs: [../data/prototype/fsm_chirp_small.npz, ../data/prototype/fsm_multisine_small.npz,
           ../data/prototype/fsm_sine_1hz_200V.npz, ../data/prototype/fsm_sine_10hz_200V.npz]
    options: {compare_with: prototype-fsm}
  inverse:
    kind: inverse
    model: fsm_model
    logs: [../data/prototype/fsm_sine_1hz_200V.npz, ../data/prototype/fsm_sine_10hz_200V.npz,
           ../data/prototype/fsm_amsine_2hz_200V.npz]
  pi:
    kind: synth-pi
    model: fsm_model
    # the paper's KPI = 0.0047 + 20.8/s gives a 4 Hz loop on the printed model; its tuning method
    # (relay feedback, Ziegler-Nichols) applied to this model instead:
    options: {method: relay-zn}
  mu:
    kind: synth-mu
    model: fsm_model
    weights: paper-prototype
    # the weights' unit is not stated (design_scale, as in paper-simulation.yaml); the printed model's modes at
    # 2-4 kHz put the crossover where the 1.5-sample delay matters, so the design includes it (design_delay)
    options: {design_scale: 2.0e-4, design_delay: true, max_iter: 5}
  # the composite law around mu (apt_design.sim.composite), series structure (the default; see the report)
  composite:
    kind: composite
    model: fsm_model
    controller: mu
    options: {structure: series}
  composite_header:
    kind: export
    artefact: composite
    options: {name: fsm_composite, precision: double}
  mu_header:
    kind: export
    artefact: mu
    model: fsm_model
    options: {name: fsm_mu, precision: double}
  feedforward_header:
    kind: export
    artefact: inverse
    options: {name: fsm_ff, precision: float}
  gimbal_model:
    kind: identify-gimbal
    logs: [../data/gimbal_az_steps.npz, ../data/gimbal_az_velocity.npz, ../data/gimbal_az_presliding.npz,
           ../data/gimbal_el_steps.npz, ../data/gimbal_el_velocity.npz, ../data/gimbal_el_presliding.npz]
  cascade:
    kind: synth-cascade
    model: gimbal_model
  sim_pi:
    kind: simulate
    model: fsm_model
    controller: pi
    options: {label: pi, plant: prototype-fsm, description: "relay Ziegler-Nichols PI on the prototype FSM"}
  sim_composite:
    kind: simulate
    model: fsm_model
    controller: mu
    feedforward: inverse
    options: {label: composite, plant: prototype-fsm,
              description: "mu-synthesis feedback (prototype weights) plus the LS-SVM feedforward"}
  sim_series:
    kind: simulate
    model: fsm_model
    controller: composite
    options: {label: series, plant: prototype-fsm,
              description: "composite law, series: the printed Bouc-Wen's inverse linearises the actuator, F and M shape the feedforward"}
  terminal_composite:
    kind: simulate-terminal
    model: fsm_model
    controller: mu
    feedforward: inverse
    cascade: cascade
    options: {label: composite, plant: prototype, n_fsm: [1, 2], coupling: calibrate}
  terminal_pi:
    kind: simulate-terminal
    model: fsm_model
    controller: pi
    cascade: cascade
    coupling_from: terminal_composite
    options: {label: pi, plant: prototype, n_fsm: [1, 2]}
  report:
    kind: report
    simulations: [sim_pi, sim_composite, sim_series]
    terminal: [terminal_pi, terminal_composite]
    options: {paper: prototype}
