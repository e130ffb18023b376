name: morphology
description: The holding targets on a different body, with no retuning - robot a scaled by 1.25 holds a standard robot b (paper §IV).
# Same topology targets, controller settings and criteria as holding.yaml. Only the
# placement follows the bodies: a's feet are 1.25 times longer, so b stands 0.20 m in
# front instead of 0.17 m (the feet keep the same ~1 cm gap). The test suite also runs the
# second case, a standard a holding b scaled by 0.8 (b at 0.16 m).
mode: dynamic
duration: 8.0
physics_dt: 0.002
control_dt: 0.02
robots:
  a: {x: 0.0, y: 0.0, yaw: 0.0, keyframe: stand, scale: 1.25}
  b: {x: 0.20, y: 0.0, yaw: 0.0, keyframe: stand, controlled: false}
pairs:
  - name: hold
    paths: [a/l_hand-r_hand, b/head-l_foot]
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 3.0, writhe: -0.45, center: [0.5, 0.3], density: 0.6}
    # after the wrap, a closes its arms onto b and keeps a 0.5-3 N squeeze
    contact: {start: 3.0, force: [0.5, 3.0]}
success:                      # judged over the hold window: from 1 s after the last keyframe to the end
  upright: true
  max_foot_slip_m: 0.01
  writhe_min_abs: 0.3
  writhe_error_max: 0.1
  center_error_max: 0.1
  density_error_max: 0.15
  contact_fraction_min: 0.8
  contact_force_min: 0.3
  contact_force_max: 5.0
  max_penetration_m: 0.003
  max_self_penetration_m: 0.002
  max_tangle_jump: 0.5
  no_fallback_after: 1.0
