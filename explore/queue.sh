#!/bin/bash
cd /work/wt/readings
PY="env PYTHONPATH=$PWD/src /work/main/.venv/bin/python explore/integ.py"
$PY paper --terms paper
$PY zero --start zero
$PY warm --start warm
for law in disorder disorder_scale natural_frequency; do $PY law_$law --law $law; done
for p in z k F zk zF kF; do $PY par_$p --params $p; done
$PY cont --start cont
