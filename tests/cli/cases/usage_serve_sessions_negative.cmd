serve --model examples/robot/plant.yaml --decide uniform --sessions -1
