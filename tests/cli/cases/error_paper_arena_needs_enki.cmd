paper --arena examples/robot/arena.yaml
