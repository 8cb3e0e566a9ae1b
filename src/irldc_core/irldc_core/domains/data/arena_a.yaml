# The e-puck arena A (paper §5.3, Fig. 10; ALGORITHM.md §12).
# Teacher's style: reach red, avoid gray, prefer green, then white over blue.
# Frame `arena`: x right, y up, origin at the outer corner of cell (0, 0).
# State = (row * cols + col) * 4 + heading (0 +x, 1 +y, 2 -x, 3 -y);
# actions 0 forward, 1 backward, 2 rotate_cw, 3 rotate_ccw, 4 stay.
name: arena_a
kind: arena
rows: 6
cols: 6
cell_size: 0.12            # metres: a 0.72 m square arena
features: [white, green, blue, gray, red]
legend: {w: white, g: green, b: blue, x: gray, r: red}
cells:                     # printed-map order: first line = top row (row 5)
  - "wwgggr"
  - "wxxbgw"
  - "wgwbgb"
  - "bgxxgw"
  - "bgwwxw"
  - "wgbbww"
goal: [red]
start: [[0, 0, 0], [0, 5, 1], [2, 2, 1], [3, 5, 2], [5, 0, 3]]
true_theta: {white: -1.0, green: -0.3, blue: -2.0, gray: -10.0, red: 10.0}
actions: [forward, backward, rotate_cw, rotate_ccw, stay]
failure: 0.05              # a primitive ends in the outcome of a random action
gamma: 0.95
