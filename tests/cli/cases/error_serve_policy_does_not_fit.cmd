serve --model examples/robot/plant.yaml --costs examples/robot/costs.csv --supervisor tests/cli/data/dcm-bad-policy.json
