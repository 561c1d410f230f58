convert examples/three-state-machine.yaml /tmp/musel-golden-never-written.gen --strict
