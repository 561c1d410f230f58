identify examples/robot/plant.yaml examples/robot/sample-traces.txt --unvisited bogus
