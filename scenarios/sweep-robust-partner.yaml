name: sweep-robust-partner
description: >-
  partner-moves over a random spread of b's motion and placement, each run with its frozen
  peer: each group of b's joints that move together scaled by its own factor
  (motion_scale) - the crouch of both legs (hip, knee and ankle with their bias, so the
  trunk stays upright) in 0.8-1.0, each side's sway and each arm in 0.8-1.2 - and b placed
  ±2 cm in x and y and turned ±0.1 rad. The crouch stops at the built-in's: its ankles are
  at -1.05 rad, where b's shins meet its soles; and the legs crouch by one factor, since
  two legs crouching by different factors with their feet planted drag a foot (the control,
  b alone: sweep-robust-partner-alone). Draws that put the robots' feet inside each other
  are rejected as invalid and not counted. The criterion frozen_min_writhe_error is
  left out (an override null: not given): it judges how strong a draw's motion is, not the holder. Results: docs/holding.md.
base: partner-moves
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
