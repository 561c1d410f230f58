info examples/three-state-machine.yaml --max-input-size 100
