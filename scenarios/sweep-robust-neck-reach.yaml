name: sweep-robust-neck-reach
description: >-
  neck-hold over its reach envelope (docs/holding.md "The neck hold's reach"):
  b placed 16-18 cm in front of a and ±1.5 cm sideways, turned ±0.1 rad and scaled
  0.95-1.05, without a push (the pushes over the whole range are sweep-robust-neck-hold's).
  Draws that put the robots' feet inside each other are rejected as invalid and not counted.
base: neck-hold
seed: 0
timeout: 600
overrides:
  recording: {enabled: false}
random:
  samples: 70
  ranges:
    robots.b.x: [0.16, 0.18]
    robots.b.y: [-0.015, 0.015]
    robots.b.yaw: [-0.1, 0.1]
    robots.b.scale: [0.95, 1.05]
