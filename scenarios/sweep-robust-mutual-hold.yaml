name: sweep-robust-mutual-hold
description: >-
  mutual-hold over a random spread of the partner: b placed ±2 cm in x and y
  around its built-in place and turned ±0.15 rad about its facing, scaled 0.9-1.1, and
  one 0.2 s push at 5 s (2 s into the hold) on the torso of either robot (the grid: a's,
  then b's, each with the same 28 draws), each horizontal component in ±7 N (so at most
  10 N). Draws that put the robots' feet inside each other are rejected as invalid and
  not counted. Results: docs/holding.md.
base: mutual-hold
seed: 0
timeout: 600
overrides:
  recording: {enabled: false}
  disturbances: [{body: a/torso, force: [0.0, 0.0, 0.0], start: 5.0, duration: 0.2}]
grid:
  disturbances[0].body: [a/torso, b/torso]
random:
  samples: 28
  ranges:
    robots.b.x: [0.21, 0.25]
    robots.b.y: [-0.02, 0.02]
    robots.b.yaw: [2.99159265, 3.29159265]
    robots.b.scale: [0.9, 1.1]
    disturbances[0].force[0]: [-7.0, 7.0]
    disturbances[0].force[1]: [-7.0, 7.0]
