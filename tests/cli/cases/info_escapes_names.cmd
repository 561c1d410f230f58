info tests/cli/data/escape-names.yaml
