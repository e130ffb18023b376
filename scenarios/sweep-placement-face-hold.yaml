name: sweep-placement-face-hold
description: >-
  face-hold over a random spread of b's placement: 21-25 cm in front of a
  (distance ±2 cm), its bearing ±0.1 rad (±2.3 cm sideways) and its heading ±0.1 rad off
  facing a (a yaw of pi ± 0.1); 16 draws (those that put the feet inside each other are invalid and not counted). Results:
  docs/holding.md.
base: face-hold
seed: 0
timeout: 600
overrides:
  recording: {enabled: false}
random:
  samples: 16
  ranges:
    robots.b.place.distance: [0.21, 0.25]
    robots.b.place.bearing: [-0.1, 0.1]
    robots.b.place.yaw: [3.04159265, 3.24159265]
