synthesize examples/three-state-machine.yaml --convention bogus
