robot --scenario tests/data/arena/unknown-key.yaml --connect 127.0.0.1:1
