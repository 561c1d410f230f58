measure examples/three-state-machine.yaml --tolerance 1e400
