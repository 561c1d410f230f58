serve --model examples/robot/plant.yaml --decide uniform --port 70000
