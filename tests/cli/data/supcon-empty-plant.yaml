# A plant whose uncontrollable events lead from the initial state to a failure 'f' that
# supcon-empty-spec.yaml forbids: supcon is empty (golden case error_supcon_empty).
musel: 1
name: runaway
events:
  - {name: go, controllable: true}
  - {name: u1}
  - {name: u2}
  - {name: f}
automata:
  - name: runaway
    initial: s0
    states:
      - {name: s0, marked: true}
      - {name: s1}
      - {name: s2}
      - {name: s3}
    transitions:
      - [s0, u1, s1]
      - [s1, u2, s2]
      - [s2, f, s3]
      - [s3, go, s0]
