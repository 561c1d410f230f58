measure tests/cli/data/bad-crc.mbp
