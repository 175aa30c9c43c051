#!/bin/bash
# Regenerates docs/nodes.md from the node declarations (cathflow list-nodes --markdown).
# Usage: scripts/gen-docs.sh [BUILD_DIR]   (default build/; builds the cathflow CLI first)
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
if [ ! -f "$build/build.ninja" ] && [ ! -f "$build/Makefile" ]; then ./scripts/build.sh; fi
cmake --build "$build" --target cathflow
tmp=$(mktemp docs/.nodes.md.XXXXXX)
"$build/bin/cathflow" list-nodes --markdown > "$tmp"
mv "$tmp" docs/nodes.md
echo "docs/nodes.md: $(grep -c '^### ' docs/nodes.md) node types"
