name: sweep-robust-partner-steps-control
description: >-
  The control of sweep-robust-partner-steps: the same draws (seed, ranges and overrides), with
  a's approach removed (the override robots.a.approach: null: not given), so a holds from
  where it stands, on the same timeline. Results: docs/holding.md.
base: partner-approach
seed: 0
timeout: 900
overrides:
  recording: {enabled: false}
  success.frozen_min_writhe_error: null
  robots.a.approach: null
random:
  samples: 80
  ranges:
    motion_scale.b.crouch: [0.8, 1.0]
    motion_scale.b.sway_left: [0.8, 1.2]
    motion_scale.b.sway_right: [0.8, 1.2]
    motion_scale.b.arm_left: [0.8, 1.2]
    motion_scale.b.arm_right: [0.8, 1.2]
    robots.b.x: [0.17, 0.195]
    robots.b.y: [-0.02, 0.02]
    robots.b.yaw: [-0.1, 0.1]
