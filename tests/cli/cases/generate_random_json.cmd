generate random --states 6 --successors 3 --seed 7 -o /tmp/musel-golden-generate-random.yaml --json
