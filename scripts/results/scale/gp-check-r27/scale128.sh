#!/bin/bash
cd "$(dirname "$0")/../../../.."
F=${FAIRL:-target/release/fairl}
OW="--set data.generate.grid=128 --set data.generate.objects=1920 --set data.generate.features=continuous --set data.generate.trajectories=400 --set data.generate.length=50 --set train.ground_truth_every=0"
TR="--set data.generate.env=terrain --set data.generate.objects= --set data.generate.colours= --set data.generate.features= --set data.generate.grid=128 --set data.generate.smoothness=4.0 --set data.generate.trajectories=400 --set data.generate.length=50 --set train.ground_truth_every=0"
for seed in 1000; do
  for cfg in objectworld-gp-split objectworld; do
    /usr/bin/time -f "%e s %M kB" $F train --config configs/$cfg.toml --out runs/scale64-gp/ow128-$cfg-$seed --force $OW --set data.generate.seed=$seed --set train.seed=$seed 2>&1 | grep -E "pearson|kB" | tail -2
    /usr/bin/time -f "%e s %M kB" $F train --config configs/$cfg.toml --out runs/scale64-gp/tr128-$cfg-$seed --force $TR --set data.generate.seed=$seed --set train.seed=$seed 2>&1 | grep -E "pearson|kB" | tail -2
  done
done
