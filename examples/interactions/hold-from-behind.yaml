name: hold-from-behind
description: a, behind b, puts both arms around b's trunk and closes them onto it.
duration: 8.0
robots:
  a: {}
  b: {place: {relative_to: a, distance: 0.17}, controlled: false}
pairs:
  - name: hold
    paths: [a/l_hand-r_hand, b/head-l_foot]
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 3.0, writhe: -0.45, center: [0.5, 0.3], density: 0.6}
    contact: {start: 3.0, force: [4.0, 5.0]}
success:
  upright: true
  writhe_error_max: 0.1
  center_error_max: 0.1
  density_error_max: 0.2
  contact_fraction_min: 0.8
  contact_force_max: 5.0
