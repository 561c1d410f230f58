# Names with terminal escape codes: musel info prints them as \x1b..., never raw (golden case
# info_escapes_names).
musel: 1
name: "esc\e]0;pwned\a"
events:
  - {name: "go\e[31mred", controllable: true}
  - {name: "stop\e[2J"}
automata:
  - name: m
    initial: "idle\e[1m"
    states:
      - {name: "idle\e[1m", marked: true}
      - {name: busy}
    transitions:
      - ["idle\e[1m", "go\e[31mred", busy]
      - [busy, "stop\e[2J", "idle\e[1m"]
