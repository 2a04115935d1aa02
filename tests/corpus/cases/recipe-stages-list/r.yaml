name: x
stages: [a, b]
