musel-arena: 1
enemy:
  post: [500]
