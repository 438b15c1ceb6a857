#!/usr/bin/env bash
# Remake the sample logs from the simulator (deterministic: fixed noise seeds, the lab's rig).
#   sample_logs/remake.sh          (from anywhere; needs `hydrolog` installed)
# tests/sim/test_sample_logs.py runs the p2p_5kg line again and checks it gives the same table.
set -euo pipefail
cd "$(dirname "$0")/.."
# empty arm, point-to-point: the calibration run (hydrolog calibrate)
hydrolog simulate paper_p2p --controller pid --load-mass 0 --duration 30 --seed 11 -o sample_logs/p2p_empty.mcap
# 5 kg, point-to-point: the estimation demo (hydrolog estimate)
hydrolog simulate paper_p2p --controller pid --load-mass 5 --duration 30 --seed 12 -o sample_logs/p2p_5kg.csv
# scenario-1 shortened to 60 s: 0, 2.5, 5, 7.5 kg for ~15 s each, every change in a dwell
hydrolog simulate load_steps --controller pid --load-schedule "0:0,12.9:2.5,29.1:5,45.4:7.5" --duration 60 --seed 13 -o sample_logs/load_steps.mcap
