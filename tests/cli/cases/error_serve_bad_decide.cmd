serve --model examples/robot/plant.yaml --decide bets
