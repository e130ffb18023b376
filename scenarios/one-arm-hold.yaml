name: one-arm-hold
description: Robot a, standing behind robot b, puts its left arm around b's chest, over its shoulder - a path through one arm and the same-side leg.
mode: dynamic
duration: 8.0
physics_dt: 0.002
control_dt: 0.02
seed: 0
robots:
  a: {keyframe: stand}
  b: {place: {relative_to: a, distance: 0.17}, keyframe: stand, controlled: false}
pairs:
  - name: hold
    # a's path runs from its left hand up the arm, down its trunk to its left foot: the arm
    # is its first third, so the tangle's center sits at c1 ~ 0.3 (holding's l_hand-r_hand
    # has it at the neck, c1 = 0.5); one arm wraps less than two (|w| ~ 0.3, not 0.45)
    paths: [a/l_hand-l_foot, b/head-l_foot]
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 3.0, writhe: -0.3, center: [0.3, 0.3], density: 0.2}
    contact: {start: 3.0, force: [1.0, 3.0]}   # one forearm: a lighter squeeze than holding's
constraints:
  sigma: 0.2
  com_margin: 0.01
  collision_distance: 0.005
success:                      # judged over the hold window: from 1 s after the last keyframe to the end
  upright: true
  max_foot_slip_m: 0.01
  writhe_min_abs: 0.2
  writhe_error_max: 0.1
  center_error_max: 0.1
  density_error_max: 0.2
  contact_fraction_min: 0.8
  contact_force_min: 0.3
  contact_force_max: 5.0
  contact_p95_force_max: 4.0   # the band's top + 1 N (95th percentile of the per-frame means)
  contact_peak_force_max: 6.0  # 2 x the band's top (the largest per-frame mean)
  holder_tilt_max_rad: 0.15
  max_penetration_m: 0.003
  max_self_penetration_m: 0.002
  max_tangle_jump: 0.5
  no_fallback_after: 1.0
