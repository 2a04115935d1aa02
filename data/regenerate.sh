#!/bin/sh
# Regenerates every shipped log in data/ from the paper's simulation plants.
# Run from the repository root with the venv's apt-sim on PATH (`make data` does this).
set -eu
G="${APT_SIM:-.venv/bin/apt-sim} generate"
D=data
# FSM, paper simulation plant (Sec. V-A). Sensor noise 0.02 µrad RMS.
$G paper-fsm -e chirp     --duration 2 --amplitude 0.5 --f0 1 --f1 1000 --noise 0.02 --seed 1 -o $D/fsm_chirp_small.npz
$G paper-fsm -e multisine --duration 2 --amplitude 0.5 --f0 1 --f1 1000 --periods 4 --noise 0.02 --seed 2 -o $D/fsm_multisine_small.npz
$G paper-fsm -e sine      --duration 2 --amplitude 50 --freq 1  --noise 0.02 --seed 3 -o $D/fsm_sine_1hz_50V.npz
$G paper-fsm -e sine      --duration 1 --amplitude 50 --freq 10 --noise 0.02 --seed 4 -o $D/fsm_sine_10hz_50V.npz
$G paper-fsm -e am-sine   --duration 5 --amplitude 50 --freq 2  --noise 0.02 --seed 9 -o $D/fsm_amsine_2hz_50V.npz
# held out for validation
$G paper-fsm -e triangle  --duration 1 --amplitude 30 --freq 2  --noise 0.02 --seed 5 -o $D/fsm_triangle_2hz_30V_holdout.npz
$G paper-fsm -e random    --duration 2 --amplitude 30 --f1 10   --noise 0.02 --seed 6 -o $D/fsm_random_10hz_30V_holdout.npz
# Gimbal, paper simulation plant: voltage steps and constant-velocity runs in both directions.
for ax in az el; do
  $G paper-gimbal -e step     --axis $ax --duration 0.6 --amplitude 4 --seed 7 -o $D/gimbal_${ax}_steps.npz
  $G paper-gimbal -e velocity --axis $ax --duration 6 --levels 0.01,0.03,0.1,0.5,1 --seed 8 -o $D/gimbal_${ax}_velocity.npz
  $G paper-gimbal -e sine --axis $ax --duration 1 --amplitude 0.6 --freq 5 --seed 10 -o $D/gimbal_${ax}_presliding.npz
done
# FSM, the prototype's parameters as printed (Sec. VI-B), for recipes/prototype.yaml. Its printed GL has a DC
# gain of 1.12 urad/V, so its references need ~200 V: the large-amplitude logs are at 200 V.
mkdir -p $D/prototype
$G prototype-fsm -e chirp     --duration 2 --amplitude 0.5 --f0 1 --f1 1000 --noise 0.02 --seed 11 -o $D/prototype/fsm_chirp_small.npz
$G prototype-fsm -e multisine --duration 2 --amplitude 0.5 --f0 1 --f1 1000 --periods 4 --noise 0.02 --seed 12 -o $D/prototype/fsm_multisine_small.npz
$G prototype-fsm -e sine      --duration 2 --amplitude 200 --freq 1  --noise 0.02 --seed 13 -o $D/prototype/fsm_sine_1hz_200V.npz
$G prototype-fsm -e sine      --duration 1 --amplitude 200 --freq 10 --noise 0.02 --seed 14 -o $D/prototype/fsm_sine_10hz_200V.npz
$G prototype-fsm -e am-sine   --duration 5 --amplitude 200 --freq 2  --noise 0.02 --seed 19 -o $D/prototype/fsm_amsine_2hz_200V.npz
