serve --model examples/robot/plant.yaml --decide uniform --host 0.0.0.0 --check
