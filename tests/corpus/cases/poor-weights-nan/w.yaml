w1: .nan
w2: 0.1
