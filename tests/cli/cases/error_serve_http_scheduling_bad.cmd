serve --model examples/robot/plant.yaml --costs examples/robot/costs.csv --http 127.0.0.1:0 --http-scheduling lowest
