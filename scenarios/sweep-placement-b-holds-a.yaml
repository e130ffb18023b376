name: sweep-placement-b-holds-a
description: >-
  b-holds-a over a random spread of its placement: b placed 15-19 cm behind a
  (distance ±2 cm), its bearing ±0.1 rad off straight behind (±1.7 cm sideways) and its
  heading ±0.1 rad; 16 draws (those that put the feet inside each other are invalid and not counted). Results: docs/holding.md.
base: b-holds-a
seed: 0
timeout: 600
overrides:
  recording: {enabled: false}
random:
  samples: 16
  ranges:
    robots.b.place.distance: [0.15, 0.19]
    robots.b.place.bearing: [3.04159265, 3.24159265]
    robots.b.place.yaw: [-0.1, 0.1]
