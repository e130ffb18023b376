name: sweep-robust-neck-hold
description: >-
  neck-hold over the robust spread of holding: b placed ±2 cm in x and y
  around its built-in place and turned ±0.15 rad, scaled 0.9-1.1, and a's torso pushed
  once for 0.2 s at 10 s (1 s into the hold window), each horizontal component in ±7 N.
  The farther and larger partners are out of the neck's reach: the criterion is then
  missed, with a warning naming what limited the reach, and nobody falls; the reach
  envelope (success over distance and size) is in docs/holding.md. Draws that put the
  robots' feet inside each other are rejected as invalid and not counted.
base: neck-hold
seed: 0
timeout: 600
overrides:
  recording: {enabled: false}
  disturbances: [{body: a/torso, force: [0.0, 0.0, 0.0], start: 10.0, duration: 0.2}]
random:
  samples: 52
  ranges:
    robots.b.x: [0.15, 0.19]
    robots.b.y: [-0.02, 0.02]
    robots.b.yaw: [-0.15, 0.15]
    robots.b.scale: [0.9, 1.1]
    disturbances[0].force[0]: [-7.0, 7.0]
    disturbances[0].force[1]: [-7.0, 7.0]
