name: sweep-placement-one-arm-hold
description: >-
  one-arm-hold over a random spread of b's placement: 15-19 cm in front of a
  (distance ±2 cm), its bearing ±0.1 rad (±1.7 cm sideways) and its heading ±0.1 rad; 16
  draws (those that put the feet inside each other are invalid and not counted). Results: docs/holding.md.
base: one-arm-hold
seed: 0
timeout: 600
overrides:
  recording: {enabled: false}
random:
  samples: 16
  ranges:
    robots.b.place.distance: [0.15, 0.19]
    robots.b.place.bearing: [-0.1, 0.1]
    robots.b.place.yaw: [-0.1, 0.1]
