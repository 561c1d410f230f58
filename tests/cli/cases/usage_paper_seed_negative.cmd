paper --seed -1
