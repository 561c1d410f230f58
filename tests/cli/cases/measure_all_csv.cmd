measure examples/robot/plant.yaml --costs examples/robot/costs.csv --all --csv /tmp/musel-golden-measure-all.csv
