# The simulated-navigation domain of the paper (§5.1; ALGORITHM.md §11).
# Teacher's style: avoid obstacles, prefer grass, otherwise ground over puddle,
# reach the goal. State = row * cols + col; actions 0 up, 1 down, 2 left, 3 right, 4 stay.
name: grid_10x10
kind: grid
rows: 10
cols: 10
features: [ground, puddle, grass, obstacle, goal]
legend: {".": ground, p: puddle, g: grass, x: obstacle, "*": goal}
cells:                      # printed-map order: first line = top row (row 9)
  - "..pp..ggg*"
  - ".xxp..gxx."
  - ".gggg.g..."
  - ".gxxg.gpp."
  - "pgp.ggg.x."
  - "pg..xx..x."
  - ".gggg.pp.."
  - ".xx.g.xx.p"
  - "pp..gggg.."
  - "....xx.g.."
goal: [goal]
start: uniform              # uniform over the non-goal cells
true_theta: {ground: -1.0, puddle: -3.0, grass: -0.2, obstacle: -10.0, goal: 10.0}
actions: [up, down, left, right, stay]
failure: 0.1                # every action fails into a random one-step move
gamma: 0.95
