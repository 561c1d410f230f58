# small-factory-spec.yaml with alpha2 declared uncontrollable (golden error_supcon_controllability_mismatch).
# The small factory's specification (Wonham & Cai 2019, Small Factory): BUF is the buffer of one
# between the machines (no overflow, no underflow), BR gives machine 2 repair priority (while
# machine 2 is down, machine 1 may not be repaired). Plant events that a component does not
# mention are self-looped in it (supcon does this). Composed: 4 states.
musel: 1
name: small-factory-spec
events:
  - {name: alpha2}  # the plant says controllable: refused
  - {name: beta1}
  - {name: lambda2}
  - {name: mu1, controllable: true}
  - {name: mu2, controllable: true}
automata:
  - name: BUF
    initial: empty
    states:
      - {name: empty, marked: true}
      - {name: full}
    transitions:
      - [empty, beta1, full]
      - [full, alpha2, empty]
  - name: BR
    initial: ok
    states:
      - {name: ok, marked: true}
      - {name: m2down}
    transitions:
      - [ok, lambda2, m2down]
      - [m2down, mu2, ok]
      - [ok, mu1, ok]
