convert examples/three-state-machine.yaml /tmp/musel-golden-convert-three-state.gen
