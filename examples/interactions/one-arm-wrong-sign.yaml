name: one-arm-wrong-sign
description: one-arm-hold's paths with the writhe's sign reversed - a target the arm cannot reach.
duration: 8.0
robots:
  a: {}
  b: {place: {relative_to: a, distance: 0.17}, controlled: false}
pairs:
  - name: hold
    paths: [a/l_hand-l_foot, b/head-l_foot]
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 3.0, writhe: 0.3, center: [0.3, 0.3], density: 0.2}
    contact: {start: 3.0, force: [1.0, 3.0]}
success:
  upright: true
  writhe_error_max: 0.1
  center_error_max: 0.1
  density_error_max: 0.2
  contact_fraction_min: 0.8
