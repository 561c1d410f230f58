info tests/cli/data/zero.yaml
