serve --model examples/robot/plant.yaml
