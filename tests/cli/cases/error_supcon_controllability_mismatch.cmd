supcon examples/wonham/small-factory.yaml tests/cli/data/spec-controllability-mismatch.yaml
