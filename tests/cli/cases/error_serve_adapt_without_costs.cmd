serve --model examples/robot/plant.yaml --decide uniform --adapt
