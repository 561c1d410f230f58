serve --model examples/robot/plant.yaml --decide uniform --auth tests/cli/data/auth-short-token.yaml
