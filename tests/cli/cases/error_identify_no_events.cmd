identify examples/robot/plant.yaml tests/cli/data/empty-traces.txt
