simulate examples/robot/scenario.yaml examples/robot/plant.yaml --missions -1
