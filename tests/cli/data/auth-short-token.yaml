musel-auth: 1
tokens:
  - {name: robot-1, role: robot, token: tooshort}
