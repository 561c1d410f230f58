serve --model examples/robot/plant.yaml --costs examples/robot/costs.csv --supervisor examples/robot/spec-s1.yaml --adapt
