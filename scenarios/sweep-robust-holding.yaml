name: sweep-robust-holding
description: >-
  holding over a random spread of the partner: b placed ±2 cm in x and y
  around its built-in place and turned ±0.15 rad, scaled 0.9-1.1, and a's torso pushed
  once for 0.2 s at 5 s (2 s into the hold), each horizontal component of the push in
  ±7 N (so at most 10 N). Draws that put the robots' feet inside each other are rejected
  as invalid and not counted. Results: docs/holding.md.
base: holding
seed: 0
timeout: 600
overrides:
  recording: {enabled: false}
  disturbances: [{body: a/torso, force: [0.0, 0.0, 0.0], start: 5.0, duration: 0.2}]
random:
  samples: 52
  ranges:
    robots.b.x: [0.15, 0.19]
    robots.b.y: [-0.02, 0.02]
    robots.b.yaw: [-0.15, 0.15]
    robots.b.scale: [0.9, 1.1]
    disturbances[0].force[0]: [-7.0, 7.0]
    disturbances[0].force[1]: [-7.0, 7.0]
