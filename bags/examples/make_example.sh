#!/bin/sh
# Regenerates bags/examples/seed3_300m/: `mi run` on field seed 3 cut to 300 m
# (seed3_300m.yaml, made with mi_sensor.field.save_field), lockstep, interruption on.
# The run directory keeps the bag, flight.png and summary.json/.md (its logs are dropped).
set -e
cd "$(dirname "$0")/../.."
tmp=$(mktemp -d)
.venv/bin/mi run --field bags/examples/seed3_300m.yaml --bags-dir "$tmp" --max-time 30 \
  --name example
rm -rf bags/examples/seed3_300m
mv "$tmp"/*_example bags/examples/seed3_300m
rm -rf bags/examples/seed3_300m/logs "$tmp"
