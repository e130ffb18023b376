name: sweep-hold-from-behind
description: hold-from-behind with b placed 15-19 cm in front of a, its bearing and heading within 0.1 rad.
base: hold-from-behind.yaml
seed: 0
overrides:
  recording: {enabled: false}
random:
  samples: 8
  ranges:
    robots.b.place.distance: [0.15, 0.19]
    robots.b.place.bearing: [-0.1, 0.1]
    robots.b.place.yaw: [-0.1, 0.1]
