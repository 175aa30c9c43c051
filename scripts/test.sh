#!/usr/bin/env bash
# Installs the packages, builds everything and runs every test (the README's test command).
# Exits non-zero when the build, the format check or any test fails.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/check-format.sh
./scripts/build.sh
cd build
ctest --output-on-failure -j "${CATHFLOW_TEST_JOBS:-2}" --timeout 900
