generate chain --states 6 --successors 2 --seed 7 -o /tmp/musel-golden-generate-chain.mbp
