musel-arena: 1
battery:
  thresholds: {medium: 1.5, low: 0.3, dead: 0.05}
