convert examples/three-state-machine.yaml examples/three-state-machine.yaml
