# examples: see examples/README.md
