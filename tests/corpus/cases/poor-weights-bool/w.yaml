w1: true
w2: 0.1
