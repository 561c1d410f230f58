serve --model examples/robot/plant.yaml --costs examples/robot/costs.csv --supervisor tests/cli/data/typo-event.yaml
