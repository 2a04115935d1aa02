# The CubeSpec fine steering mirror end to end, from its real measured logs (data/cubespec-fsm/, CC BY 4.0,
# M. Floren, KU Leuven; Floren et al., ISMA-USD 2024): 3 piezo inputs (V), 3 displacement outputs (µm),
# multisines at 100, 200 and 300 mV, six realizations each, sampled at the bench's 6.4 kHz.
# identify (one compact model for every level with the command's defaults, its structure chosen on realization 6 of each level)
# -> a 3x3 robust controller (mu with the levels' spread as an input uncertainty per actuator)
# -> exported MIMO C header (NAME_step_vec) and JSON
# -> the digital loop on the identified model at every level and on an independent per-input model
# -> report (tracking, cross-coupling, multi-loop disk margins, singular-value loop shapes).
name: cubespec
fs: 6400
stages:
  identified:
    kind: identify-scheduled
    logs: [../data/cubespec-fsm/train_100mV_r1.npz, ../data/cubespec-fsm/train_100mV_r2.npz,
           ../data/cubespec-fsm/train_100mV_r3.npz, ../data/cubespec-fsm/train_100mV_r4.npz,
           ../data/cubespec-fsm/train_100mV_r5.npz, ../data/cubespec-fsm/train_100mV_r6.npz,
           ../data/cubespec-fsm/train_200mV_r1.npz, ../data/cubespec-fsm/train_200mV_r2.npz,
           ../data/cubespec-fsm/train_200mV_r3.npz, ../data/cubespec-fsm/train_200mV_r4.npz,
           ../data/cubespec-fsm/train_200mV_r5.npz, ../data/cubespec-fsm/train_200mV_r6.npz,
           ../data/cubespec-fsm/train_300mV_r1.npz, ../data/cubespec-fsm/train_300mV_r2.npz,
           ../data/cubespec-fsm/train_300mV_r3.npz, ../data/cubespec-fsm/train_300mV_r4.npz,
           ../data/cubespec-fsm/train_300mV_r5.npz, ../data/cubespec-fsm/train_300mV_r6.npz]
    # the command's defaults: the compact model, its structure (32/40 poles x 40/60 states, plain or refined
    # schedule) chosen on the last realization of each level, FRF lines below where the realizations disagree
    # by more than 10 % left out (the cut chosen from the logs), the pole schedule refined by output error and
    # the actuators' input factors affine in the level (docs/identify.md, "apt-identify scheduled")
  # an independent plant for the closed loop: the per-input scheduled form (180 states), fitted separately
  independent:
    kind: identify-scheduled
    logs: [../data/cubespec-fsm/train_100mV_r1.npz, ../data/cubespec-fsm/train_100mV_r2.npz,
           ../data/cubespec-fsm/train_100mV_r3.npz, ../data/cubespec-fsm/train_100mV_r4.npz,
           ../data/cubespec-fsm/train_100mV_r5.npz, ../data/cubespec-fsm/train_100mV_r6.npz,
           ../data/cubespec-fsm/train_200mV_r1.npz, ../data/cubespec-fsm/train_200mV_r2.npz,
           ../data/cubespec-fsm/train_200mV_r3.npz, ../data/cubespec-fsm/train_200mV_r4.npz,
           ../data/cubespec-fsm/train_200mV_r5.npz, ../data/cubespec-fsm/train_200mV_r6.npz,
           ../data/cubespec-fsm/train_300mV_r1.npz, ../data/cubespec-fsm/train_300mV_r2.npz,
           ../data/cubespec-fsm/train_300mV_r3.npz, ../data/cubespec-fsm/train_300mV_r4.npz,
           ../data/cubespec-fsm/train_300mV_r5.npz, ../data/cubespec-fsm/train_300mV_r6.npz]
    options: {form: per-input, poles: 60}
  # targets: peak sensitivity 2, decoupled by the 3x3 design (coupling in the report); the bandwidth searched: the
  # largest whose verified design keeps 3 dB / 30 deg of multi-loop disk margin and mu < 1 at every level (the
  # trials and the trade curve in the report; bandwidth_hz: N designs at N Hz instead)
  controller:
    kind: synth-mimo
    model: identified
    options: {peak_sensitivity: 2.0, effort: 0.05, rolloff: 5.0, order: 30, max_iter: 2}
  header:
    kind: export
    artefact: controller
    options: {format: c, name: cubespec, method: tustin}
  header_json:
    kind: export
    artefact: controller
    options: {format: json, name: cubespec, method: tustin}
  loops:
    kind: simulate-mimo
    controller: controller
    models: [identified, independent]
    options: {duration: 0.03}
  report:
    kind: report
