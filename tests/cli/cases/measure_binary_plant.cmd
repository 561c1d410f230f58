measure tests/cli/data/chain-6.mbp
