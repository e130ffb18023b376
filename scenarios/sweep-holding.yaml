name: sweep-holding
description: >-
  The holding scenario with robot b placed 18-30 cm in front of a and turned by up to
  ±0.2 rad (4 x 3 runs of 5 s, recording off; the hold target is reached at 3 s and the
  hold judged over 4-5 s, 51 control frames): the hold is reached out to about 26 cm,
  beyond that the arms fall short of the target.
base: holding
seed: 0
timeout: 120
overrides:
  duration: 5.0   # the hold window (last keyframe + 1 s to the end) must hold >= 25 frames
  recording: {enabled: false}
grid:
  robots.b.x: [0.18, 0.22, 0.26, 0.30]
  robots.b.yaw: [-0.2, 0.0, 0.2]
