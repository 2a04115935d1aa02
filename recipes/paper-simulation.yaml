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
    options: {method: given, kp: 0.0052, ki: 23.0}   # the paper's baseline KPI (SPEC 4.2)
  pi_80hz:
    kind: synth-pi
    model: fsm_model
    options: {method: target, phase_margin: 60, crossover_hz: 80}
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
    options: {label: composite, plant: paper-fsm,
              description: "the paper's composite scheme with the PI as its feedback half (the H-infinity half is pending, issue 5)"}
  report:
    kind: report
    simulations: [sim_pi, sim_pi_ff]
