musel-arena: 1
name: typo
robot:
  radius: 22
  max_sped: 40
