measure tests/cli/data/typo-event.yaml --json
