info tests/cli/data/truncated.mbp
