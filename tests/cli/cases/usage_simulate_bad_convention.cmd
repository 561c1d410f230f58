simulate examples/robot/scenario.yaml examples/robot/plant.yaml --convention bogus
