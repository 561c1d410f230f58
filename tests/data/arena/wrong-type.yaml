musel-arena: 1
base:
  position: [110, one hundred]
  radius: 60
