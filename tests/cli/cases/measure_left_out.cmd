measure examples/robot/plant.yaml --costs examples/robot/costs.csv
