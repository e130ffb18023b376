name: mutual-hold
description: Two robots holding each other face to face - a's arms around b's trunk and b's around a's, both pairs controlled at once (paper §III).
mode: dynamic
duration: 8.0
physics_dt: 0.002
control_dt: 0.02
robots:
  a: {x: 0.0, y: 0.0, yaw: 0.0, keyframe: stand}
  b: {x: 0.23, y: 0.0, yaw: 3.14159265, keyframe: stand}
pairs:
  - name: a_holds_b
    paths: [a/l_hand-r_hand, b/head-l_foot]
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 3.0, writhe: -0.35, center: [0.5, 0.3], density: 0.6}
  - name: b_holds_a
    paths: [b/l_hand-r_hand, a/head-l_foot]
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 3.0, writhe: -0.35, center: [0.5, 0.3], density: 0.6}
success:
  upright: true
  max_foot_slip_m: 0.01
  writhe_min_abs: 0.2
  writhe_error_max: 0.15
  max_penetration_m: 0.005
  max_self_penetration_m: 0.002
  no_fallback_after: 1.0
