name: b-holds-a
description: Robot b, standing behind robot a, puts its arms around a's trunk - holding with the roles swapped, b placed relative to a.
mode: dynamic
duration: 8.0
physics_dt: 0.002
control_dt: 0.02
seed: 0
robots:
  a: {keyframe: stand, controlled: false}
  # 17 cm behind a (bearing pi: straight behind, in a's frame), facing the way a faces
  b: {place: {relative_to: a, distance: 0.17, bearing: 3.14159265}, keyframe: stand}
pairs:
  - name: hold
    paths: [b/l_hand-r_hand, a/head-l_foot]   # the holder's path first
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 3.0, writhe: -0.45, center: [0.5, 0.3], density: 0.6}
    contact: {start: 3.0, force: [4.0, 5.0]}
constraints:
  sigma: 0.2
  com_margin: 0.01
  collision_distance: 0.005
success:                      # judged over the hold window: from 1 s after the last keyframe to the end
  upright: true
  max_foot_slip_m: 0.01
  writhe_min_abs: 0.3
  writhe_error_max: 0.1
  center_error_max: 0.1
  density_error_max: 0.2
  contact_fraction_min: 0.8
  contact_force_min: 0.3
  contact_force_max: 5.0
  contact_p95_force_max: 6.0   # the band's top + 1 N (95th percentile of the per-frame means)
  contact_peak_force_max: 10.0  # 2 x the band's top (the largest per-frame mean)
  holder_tilt_max_rad: 0.15
  max_penetration_m: 0.003
  max_self_penetration_m: 0.002
  max_tangle_jump: 0.5
  no_fallback_after: 1.0
