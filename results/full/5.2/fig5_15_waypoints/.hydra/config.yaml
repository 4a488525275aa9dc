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
steps_per_corner: 100
iterations: 50
dt: 0.1
K:
- 0.2
- 0.2
- 0.2
- 0.2
- 0.2
- 0.2
gamma: 100.0
mappings:
- fd
- jt
smoke: false
