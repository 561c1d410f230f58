# The worked example of docs/theory.md §2: μ = (15/77, −4/385, −68/77).
musel: 1
name: three-state-machine
events:
  - {name: a, controllable: true}
  - {name: b}
  - {name: f}
  - {name: r, controllable: true}
automata:
  - name: machine
    initial: idle
    states:
      - {name: idle, chi: 0.2}
      - {name: busy}
      - {name: down, chi: -1}
    transitions:            # [source, event, target] or [source, event, target, cost]
      - [idle, a, busy, 0.5]
      - [busy, b, idle, 0.4]
      - [busy, f, down, 0.1]
      - [down, r, idle, 0.6]
