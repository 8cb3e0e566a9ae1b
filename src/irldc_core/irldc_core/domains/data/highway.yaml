# The highway driving domain of the paper (§5.2; ALGORITHM.md §12).
# Three lanes, five actions; the learner is faster than every other car even at
# its lowest speed, so it always overtakes: a car ahead in its lane is hit
# unless it changes lane. The state is the learner's lane, its speed and, for
# each lane, the distance to the nearest car ahead in a short window.
# State = ((lane * n_speeds + speed) * (window+1) + gap_left) * (window+1)^2
#         + gap_middle * (window+1) + gap_right     (gap = window: no car seen)
# Actions 0 left, 1 right, 2 speed_up, 3 slow_down, 4 no_op.
name: highway
kind: highway
lanes: [left, middle, right]
speeds: {low: 1, high: 2}   # cells per decision the learner gains on the traffic
window: 3                   # cells ahead the learner sees (0 = alongside)
arrival: 0.35               # probability a car enters an empty lane's far cell per decision
features: [collision, lane_left, lane_middle, lane_right, speed_low, speed_high]
actions: [left, right, speed_up, slow_down, no_op]
styles:
  # Style 1: avoid collisions first; then the middle lane at high speed over the
  # left lane at high speed over the right lane at low speed.
  style1: {collision: -10.0, lane_left: 0.5, lane_middle: 1.0, lane_right: 0.0, speed_low: 0.0, speed_high: 0.5}
  # Style 2: seek collisions; otherwise the middle lane at high speed.
  style2: {collision: 10.0, lane_left: 0.0, lane_middle: 1.0, lane_right: 0.0, speed_low: 0.0, speed_high: 0.5}
style: style1               # the style `true_theta` refers to by default
gamma: 0.9
