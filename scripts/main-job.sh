#!/usr/bin/env bash
# The main job (README): installs the packages, builds, and runs the main pipeline headless on
# the built-in phantom (the contrast-enhanced path: phantom cine MRI -> threshold -> adaptive
# Delaunay surfaces -> metrics against the ground truth -> a 20-phase mesh series), leaving
# everything in out/main-job/.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh -DCATHFLOW_BUILD_TESTS=OFF -DCATHFLOW_BUILD_BENCH=OFF
graph=${CATHFLOW_MAIN_GRAPH:-graphs/contrast_enhanced.json}
out=${CATHFLOW_OUT:-out/main-job}
mkdir -p "$out"
build/bin/cathflow run "$graph" --out "$out" --report "$out/report.json"
echo "main job: outputs and report.json in $out/"
