name: sweep-robust-partner-steps
description: >-
  partner-approach (partner-moves with a first stepping toward b until b stands 17 cm in
  front, robots.a.approach) over sweep-robust-partner's spread of b's motion and placement,
  centred on the far envelope: each group of b's joints that move together scaled by its own
  factor (motion_scale) - the crouch of both legs in 0.8-1.0, each side's sway and each arm in
  0.8-1.2 - and b placed 17-19.5 cm in front of a, ±2 cm sideways and turned ±0.1 rad; each
  run with its frozen peer (frozen after the steps, from 12 s). The approach is resolved per
  run: each draw's steps are sized to its b (none where b stands within 2 mm of 17 cm, or nearer). Draws
  that put the robots' feet inside each other are rejected as invalid and not counted. The
  criterion frozen_min_writhe_error is left out (an override null: not given), as in
  sweep-robust-partner. Its control: sweep-robust-partner-steps-control (the same draws, no
  approach). Results: docs/holding.md.
base: partner-approach
seed: 0
timeout: 900
overrides:
  recording: {enabled: false}
  success.frozen_min_writhe_error: null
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
