musel-arena: 1
arena:
  size: [1000, 700]
  obstacles:
    - {name: crate, center: [150, 600], size: [80, 80]}
units:
  blue: {position: [150, 620]}
