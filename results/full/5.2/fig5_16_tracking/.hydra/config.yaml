seed: 0
robot: ur10
q0:
- 0.0
- -1.2
- 1.6
- -1.97
- -1.5708
- 0.0
square_side: 0.4
speed: 0.2
sample_rate: 100.0
iterations: 10
dt: 0.1
k_p:
- 0.5
- 1.0
- 2.0
- 5.0
- 10.0
- 20.0
- 50.0
K: 1.0
gamma: 100.0
smoke: false
