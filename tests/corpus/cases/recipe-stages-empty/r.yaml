name: x
fs: 1000
stages: {}
