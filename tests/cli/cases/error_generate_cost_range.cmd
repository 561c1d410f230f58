generate chain --states 10 --cost-lo 0.9 --cost-hi 0.5 -o /tmp/musel-golden-never-written.mbp
