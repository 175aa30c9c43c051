#!/usr/bin/env bash
# The main job (README): installs the packages, builds, and runs the main pipeline headless on
# the built-in phantom, leaving everything in out/main-job/.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh -DCATHFLOW_BUILD_TESTS=OFF -DCATHFLOW_BUILD_BENCH=OFF
graph=${CATHFLOW_MAIN_GRAPH:-graphs/main_job.json}
out=${CATHFLOW_OUT:-out/main-job}
mkdir -p "$out"
build/bin/cathflow run "$graph" --out "$out" --report "$out/report.json"
echo "main job: outputs and report.json in $out/"
