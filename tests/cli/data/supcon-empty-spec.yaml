# Never 'f' (uncontrollable in the plant too): with supcon-empty-plant.yaml, supcon is empty.
musel: 1
name: never-f
events:
  - {name: f}
automata:
  - name: never-f
    initial: ok
    states:
      - {name: ok, marked: true}
    alphabet: [f]           # in the alphabet, on no transition: refused everywhere
    transitions: []
