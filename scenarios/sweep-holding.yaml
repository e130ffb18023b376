name: sweep-holding
description: >-
  The holding scenario with robot b placed 16-18 cm in front of a and turned by up to
  ±0.2 rad (3 x 3 runs of 4 s, recording off; the hold target is reached at 3 s).
base: holding
seed: 0
timeout: 120
overrides:
  duration: 4.0
  recording: {enabled: false}
grid:
  robots.b.x: [0.16, 0.17, 0.18]
  robots.b.yaw: [-0.2, 0.0, 0.2]
