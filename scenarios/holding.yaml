name: holding
description: Robot a, standing behind robot b, puts its arms around b's trunk from upright postures (paper Fig. 7 top).
mode: dynamic
duration: 8.0
physics_dt: 0.002
control_dt: 0.02
seed: 0
robots:
  a: {x: 0.0, y: 0.0, yaw: 0.0, keyframe: stand}
  b: {x: 0.17, y: 0.0, yaw: 0.0, keyframe: stand, controlled: false}
pairs:
  - name: hold
    paths: [a/l_hand-r_hand, b/head-l_foot]
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 3.0, writhe: -0.45, center: [0.5, 0.3], density: 0.6}
constraints:
  sigma: 0.2
  com_margin: 0.01
  collision_distance: 0.005
success:
  upright: true
  max_foot_slip_m: 0.01
  writhe_min_abs: 0.3
  writhe_error_max: 0.1
  max_penetration_m: 0.005
  max_self_penetration_m: 0.002
  no_fallback_after: 1.0
