name: sweep-push
description: >-
  Pushes on a's torso during the hold: 0.2 s of 6-16 N (in 2 N steps) from the front (force -x, a pushed
  backwards, away from b), the back (+x), the left (-y) and the right (+y), 5 s into
  `holding` (the hold target is reached at 3 s), with and without eq. 9's ZMP rows
  (6 magnitudes x 4 directions x 2 = 48 runs of 8 s, recording off). The largest push
  survived per direction is the largest magnitude whose run exits 0 (both robots upright,
  the hold's criteria met).
base: holding
seed: 0
timeout: 120
overrides:
  recording: {enabled: false}
  disturbances: [{body: a/torso, force: [0.0, 0.0, 0.0], start: 5.0, duration: 0.2}]
grid:
  constraints.zmp: [false, true]
  disturbances[0].force:
    - [-6.0, 0.0, 0.0]
    - [-8.0, 0.0, 0.0]
    - [-10.0, 0.0, 0.0]
    - [-12.0, 0.0, 0.0]
    - [-14.0, 0.0, 0.0]
    - [-16.0, 0.0, 0.0]
    - [6.0, 0.0, 0.0]
    - [8.0, 0.0, 0.0]
    - [10.0, 0.0, 0.0]
    - [12.0, 0.0, 0.0]
    - [14.0, 0.0, 0.0]
    - [16.0, 0.0, 0.0]
    - [0.0, -6.0, 0.0]
    - [0.0, -8.0, 0.0]
    - [0.0, -10.0, 0.0]
    - [0.0, -12.0, 0.0]
    - [0.0, -14.0, 0.0]
    - [0.0, -16.0, 0.0]
    - [0.0, 6.0, 0.0]
    - [0.0, 8.0, 0.0]
    - [0.0, 10.0, 0.0]
    - [0.0, 12.0, 0.0]
    - [0.0, 14.0, 0.0]
    - [0.0, 16.0, 0.0]
