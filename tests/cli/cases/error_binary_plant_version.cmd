info tests/cli/data/version-2.mbp --json
