# The e-puck arena B: the same features and teacher's style as arena A, a
# different layout (paper §5.3, Fig. 10): learn in one, evaluate in the other.
name: arena_b
kind: arena
rows: 6
cols: 6
cell_size: 0.12
features: [white, green, blue, gray, red]
legend: {w: white, g: green, b: blue, x: gray, r: red}
cells:                     # printed-map order: first line = top row (row 5)
  - "wbwwgg"
  - "bxxwgx"
  - "rgggbw"
  - "wxbgxw"
  - "wbbgww"
  - "wwxgbw"
goal: [red]
start: [[0, 5, 1], [0, 0, 0], [5, 5, 2], [2, 0, 3], [5, 2, 3]]
true_theta: {white: -1.0, green: -0.3, blue: -2.0, gray: -10.0, red: 10.0}
actions: [forward, backward, rotate_cw, rotate_ccw, stay]
failure: 0.05
gamma: 0.95
