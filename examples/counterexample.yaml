# docs/theory.md §4: the paper's "keep the one best controllable event" rule is not optimal.
# q0 can take a (controllable) to the good q1, b (controllable) to the half-good q2, or u
# (uncontrollable) to the bad q3; all three return to q0.
#   everything enabled (optimal):   mu(q0) = -2/11
#   the paper's rule (keeps a):     mu(q0) = -54/55
#   best single event (keeps b):    mu(q0) = -9/22
musel: 1
name: counterexample
events:
  - {name: a, controllable: true}
  - {name: b, controllable: true}
  - {name: u}
  - {name: r}
automata:
  - name: counterexample
    initial: q0
    states:
      - {name: q0}
      - {name: q1, chi: 1}
      - {name: q2, chi: 0.5}
      - {name: q3, chi: -1}
    transitions:
      - [q0, a, q1, 0.1]
      - [q0, b, q2, 0.4]
      - [q0, u, q3, 0.4]
      - [q1, r, q0, 0.5]
      - [q2, r, q0, 0.5]
      - [q3, r, q0, 0.5]
