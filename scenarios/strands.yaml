name: strands
description: Two serial chains twisted around each other to a target writhe, center and density (paper Figs. 3-5).
mode: kinematic
duration: 6.0
control_dt: 0.02
robots:
  a: {model: strand, x: 0.0, y: 0.0, yaw: 0.0, keyframe: bent}
  b: {model: strand, x: 0.08, y: 0.0, yaw: 1.5708, keyframe: bent}
pairs:
  - name: twist
    paths: [a/base-tip, b/base-tip]
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 4.0, writhe: 0.8, center: [0.5, 0.5], density: 0.0}
constraints:
  sigma: 0.2
  collision_distance: 0.002
controller:
  iterations: 2
success:
  writhe_error_max: 0.05
  center_error_max: 0.1
  density_error_max: 0.15
  max_penetration_m: 0.005
  max_writhe_jump: 0.5
