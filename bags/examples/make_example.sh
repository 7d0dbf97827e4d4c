#!/bin/sh
# Regenerates bags/examples/seed3_300m/: `mi run` on field seed 3 cut to 300 m
# (seed3_300m.yaml, made with mi_sensor.field.save_field), lockstep, interruption on.
# The run directory keeps the bag, flight.png and summary.json/.md (its logs, the FDM checkpoint
# and the run's ros_domain_id file are dropped: they belong to the live run).
set -e
cd "$(dirname "$0")/../.."
tmp=$(mktemp -d)
.venv/bin/mi run --field bags/examples/seed3_300m.yaml --bags-dir "$tmp" --max-time 30 \
  --name example
rm -rf bags/examples/seed3_300m
mv "$tmp"/*_example bags/examples/seed3_300m
rm -rf bags/examples/seed3_300m/logs bags/examples/seed3_300m/fdm.checkpoint \
  bags/examples/seed3_300m/ros_domain_id "$tmp"
