paper --engine physics
