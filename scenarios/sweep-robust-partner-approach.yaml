name: sweep-robust-partner-approach
description: >-
  sweep-robust-partner's draws (the same seed, ranges and count: b's motion scaled per group
  of joints that move together, b placed ±2 cm around partner-moves's 17 cm in x and y and
  turned ±0.1 rad) with a holder that steps: partner-approach, partner-moves with a first
  stepping toward b until b stands 17 cm in front (robots.a.approach, each draw's steps
  sized to its own b: none where b stands within 17.2 cm) and the hold's timeline 8.5 s
  later. Each run with its frozen peer (from 12 s, b's motion start). Draws that put the
  robots' feet inside each other are rejected as invalid and not counted, as in
  sweep-robust-partner; frozen_min_writhe_error is left out, as there. Its control is
  sweep-robust-partner itself (the same draws, a holding from where it stands). Results:
  docs/holding.md.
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
    robots.b.x: [0.15, 0.19]
    robots.b.y: [-0.02, 0.02]
    robots.b.yaw: [-0.1, 0.1]
