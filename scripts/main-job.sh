#!/usr/bin/env bash
# The main job (README): installs the packages, builds, and runs the whole simulated procedure on
# the built-in phantom — `cathflow run graphs/procedure.json --out out/main-job` — leaving the mesh
# series, the overlay video and key frames, and report.html / report.json in out/main-job/.
# CATHFLOW_OUT changes the output folder; extra arguments go to `cathflow run` (e.g. --set ...).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
# The programs and the editor (no tests, benchmarks or examples), in build/ like the test command:
# build.sh states every option, so whichever of the two scripts runs next configures build/ for
# itself (test.sh turns the tests back on; nothing is left to the cache).
./scripts/build.sh -DCATHFLOW_BUILD_TESTS=OFF -DCATHFLOW_BUILD_BENCH=OFF \
  -DCATHFLOW_BUILD_EXAMPLES=OFF -DCATHFLOW_BUILD_EDITOR=ON
graph=${CATHFLOW_MAIN_GRAPH:-graphs/procedure.json}
out=${CATHFLOW_OUT:-out/main-job}
mkdir -p "$out"
build/bin/cathflow run "$graph" --out "$out" "$@"
echo "main job: open $out/report.html (figures as data in $out/report.json)"
