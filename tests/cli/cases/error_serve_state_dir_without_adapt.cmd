serve --model examples/robot/plant.yaml --decide uniform --state-dir build/never-made
