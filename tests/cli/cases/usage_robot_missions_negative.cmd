robot --scenario examples/robot/arena.yaml --connect 127.0.0.1:1 --missions -1
