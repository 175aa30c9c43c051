#!/bin/bash
# Regenerates docs/nodes.md from the node declarations (cathflow list-nodes --markdown).
# Usage: scripts/gen-docs.sh [BUILD_DIR]   (default build/; configures it and builds the CLI first)
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
# Every node folder, whatever the folder's cache holds (a subset would leave node types out of
# the docs); the other options as build.sh states them. Only the CLI is built.
CATHFLOW_NODE_FOLDERS=all source scripts/options.sh
cmake -S . -B "$build" "${release_options[@]}" >/dev/null
cmake --build "$build" --target cathflow
tmp=$(mktemp docs/.nodes.md.XXXXXX)
"$build/bin/cathflow" list-nodes --markdown > "$tmp"
mv "$tmp" docs/nodes.md
echo "docs/nodes.md: $(grep -c '^### ' docs/nodes.md) node types"
