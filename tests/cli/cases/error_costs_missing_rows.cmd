measure examples/three-state-machine.yaml --costs tests/cli/data/partial-costs.csv
