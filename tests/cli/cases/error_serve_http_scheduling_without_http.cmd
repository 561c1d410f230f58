serve --model examples/robot/plant.yaml --costs examples/robot/costs.csv --http-scheduling idle
