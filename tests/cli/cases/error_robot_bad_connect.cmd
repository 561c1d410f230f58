robot --scenario examples/robot/arena.yaml --connect localhost
