#!/usr/bin/env bash
# Configures and builds cathflow into build/ (Release) with every option stated (scripts/options.sh):
# the programs, the editor, the tests, benchmarks and examples. Extra arguments go to cmake after
# those, so they win (main-job.sh passes -DCATHFLOW_BUILD_TESTS=OFF ...). Env: CATHFLOW_JOBS,
# CATHFLOW_NODE_FOLDERS (all | none | a ';'-list).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/options.sh
jobs=${CATHFLOW_JOBS:-$(nproc)}
cmake -S . -B build "${release_options[@]}" "$@"
cmake --build build -j "$jobs"
