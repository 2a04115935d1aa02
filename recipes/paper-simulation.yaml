# The main job: the paper's simulation plants, from the shipped logs to firmware headers.
name: paper-simulation
fs: 10000
stages:
  fsm_model:
    kind: identify-fsm
    logs: [../data/fsm_chirp_small.npz, ../data/fsm_multisine_small.npz,
           ../data/fsm_sine_1hz_50V.npz, ../data/fsm_sine_10hz_50V.npz]
  inverse:
    kind: inverse
    model: fsm_model
    logs: [../data/fsm_sine_1hz_50V.npz, ../data/fsm_sine_10hz_50V.npz, ../data/fsm_amsine_2hz_50V.npz]
  pi:
    kind: synth-pi
    model: fsm_model
    options: {method: given, kp: 0.0052, ki: 23.0}   # the paper's baseline KPI (docs/physics.md, controllers)
  pi_80hz:
    kind: synth-pi
    model: fsm_model
    options: {method: target, phase_margin: 60, crossover_hz: 80}
  mu:
    kind: synth-mu
    model: fsm_model
    weights: paper-sim
    # the paper's weights (docs/physics.md, controllers); they are unit-dependent (w2 weighs volts against the error) and the paper does not
    # state its unit: designing on 2e-4 * d*GL gives its composite margins (benchmarks/robust_synth.py prints
    # the sweep). The design includes the 1.5-sample delay of the 10 kHz loop (design_delay): without it, mu
    # rewards controllers whose margins the delay then eats. D-K mu-synthesis, then balanced truncation.
    options: {design_scale: 2.0e-4, design_delay: true, max_iter: 6}
  # the composite law around mu (apt_design.sim.composite): the three structures, designed with the same
  # limits (u_limit auto: 3x the voltage that holds the mirror at +-1 mrad) and simulated side by side below;
  # series is the default (the report says why). The library's defaults throughout: shaping auto takes the
  # optimal step profile (linear programs over the model's error corners, apt_design.synth.step_profile)
  # where it rises faster than the moved-pole filter without overshooting more on plants around the model;
  # benchmarks/composite_class.py prints both across plants.
  composite:
    kind: composite
    model: fsm_model
    controller: mu
    options: {structure: series}
  composite_two_dof:
    kind: composite
    model: fsm_model
    controller: mu
    feedforward: inverse
    options: {structure: two-dof}
  composite_additive:
    kind: composite
    model: fsm_model
    controller: mu
    feedforward: inverse
    options: {structure: additive}
  composite_header:
    kind: export
    artefact: composite
    options: {name: fsm_composite, precision: double}
  mu_header:
    kind: export
    artefact: mu
    model: fsm_model
    options: {name: fsm_mu, precision: double}
  pi_header:
    kind: export
    artefact: pi
    model: fsm_model
    options: {name: fsm_pi, precision: double}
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
  cascade_header:
    kind: export
    artefact: cascade
    options: {name: gimbal}
  sim_pi:
    kind: simulate
    model: fsm_model
    controller: pi
    options: {label: pi, plant: paper-fsm}
  sim_pi_ff:
    kind: simulate
    model: fsm_model
    controller: pi
    feedforward: inverse
    options: {label: pi+ff, plant: paper-fsm, description: "the PI with the LS-SVM inverse-hysteresis feedforward"}
  sim_mu:
    kind: simulate
    model: fsm_model
    controller: mu
    options: {label: mu, plant: paper-fsm, description: "the mu-synthesis feedback alone"}
  sim_composite:
    kind: simulate
    model: fsm_model
    controller: mu
    feedforward: inverse
    options: {label: composite, plant: paper-fsm,
              description: "the paper's composite controller: mu-synthesis feedback plus the LS-SVM feedforward"}
  sim_series:
    kind: simulate
    model: fsm_model
    controller: composite
    options: {label: series, plant: paper-fsm,
              description: "composite law, series: the identified Bouc-Wen inverse linearises the actuator, F and M shape the feedforward"}
  sim_two_dof:
    kind: simulate
    model: fsm_model
    controller: composite_two_dof
    options: {label: two-dof, plant: paper-fsm,
              description: "composite law, two-dof: LS-SVM feedforward through F, feedback on the reference model"}
  sim_additive:
    kind: simulate
    model: fsm_model
    controller: composite_additive
    options: {label: additive (limits), plant: paper-fsm,
              description: "composite law, additive (the paper's structure) with the same voltage limits"}
  terminal_composite:
    kind: simulate-terminal
    model: fsm_model
    controller: mu
    feedforward: inverse
    cascade: cascade
    # the gimbal carrying 1, 2, 3 FSMs on a moving, vibrating base; the coupling between the mirrors is
    # calibrated so that two targets lose the paper's 0.77 % (Table III), then used for both controllers; the
    # paper's plants (plant: paper), as every simulation of this reproduction
    options: {label: composite, plant: paper, n_fsm: [1, 2, 3], coupling: calibrate}
  terminal_pi:
    kind: simulate-terminal
    model: fsm_model
    controller: pi
    cascade: cascade
    coupling_from: terminal_composite
    options: {label: pi, plant: paper, n_fsm: [1, 2, 3]}
  terminal_series:
    kind: simulate-terminal
    model: fsm_model
    controller: composite
    cascade: cascade
    coupling_from: terminal_composite
    options: {label: series, plant: paper, n_fsm: [1, 2, 3]}
  report:
    kind: report
    simulations: [sim_pi, sim_pi_ff, sim_mu, sim_composite, sim_series, sim_two_dof, sim_additive]
    terminal: [terminal_pi, terminal_composite, terminal_series]
