# State 'busy' has costs summing to 1 - 1e-16 (0.9999999999999999): the measure's error bound
# 1/(1 - tau) cannot be certified (golden case error_measure_uncertified).
musel: 1
name: row-sum-one
events:
  - {name: a, controllable: true}
  - {name: b}
automata:
  - name: m
    initial: idle
    states:
      - {name: idle, chi: 0.2}
      - {name: busy, chi: -0.1}
    transitions:
      - [idle, a, busy, 0.5]
      - [busy, b, idle, 0.9999999999999999]
