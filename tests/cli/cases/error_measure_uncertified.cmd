measure tests/cli/data/row-sum-one.yaml
