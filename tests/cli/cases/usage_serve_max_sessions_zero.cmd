serve --model examples/robot/plant.yaml --decide uniform --max-sessions 0
