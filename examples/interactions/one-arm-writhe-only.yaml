name: one-arm-writhe-only
description: a's left arm reaches around b, judged on its writhe alone.
duration: 5.0
robots:
  a: {}
  b: {place: {relative_to: a, distance: 0.17}, controlled: false}
pairs:
  - name: hold
    paths: [a/l_hand-l_foot, b/head-l_foot]
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 3.0, writhe: -0.3, center: [0.5, 0.5], density: 0.0}
success:
  writhe_error_max: 0.1
