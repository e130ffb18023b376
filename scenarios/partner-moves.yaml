name: partner-moves
description: Robot a keeps its hold while robot b, not topology-controlled, sways, crouches, swings its arms and turns its head (paper §IV).
mode: dynamic
duration: 12.0
physics_dt: 0.002
control_dt: 0.02
robots:
  a: {x: 0.0, y: 0.0, yaw: 0.0, keyframe: stand}
  b: {x: 0.17, y: 0.0, yaw: 0.0, keyframe: stand, controlled: false}
pairs:
  - name: hold
    paths: [a/l_hand-r_hand, b/head-l_foot]
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 3.0, writhe: -0.45, center: [0.5, 0.3], density: 0.6}
partner_motion:
  # b's feet stay planted: a lateral sway through hips and ankles (opposite rolls keep the
  # soles flat), a slow crouch and rise (one-sided, bias = amplitude) (hip, knee and ankle pitch in the ratio -1 : 2 : -1
  # keep the soles flat and the trunk upright), arm swings and head turns. No trunk twist:
  # a Nao cannot yaw its trunk with both feet planted - its two HipYawPitch joints are one
  # motor, and their axes' yaw components have opposite signs (models/nao/README.md).
  b:
    - {joint: LHipRoll, amplitude: 0.06, period: 3.0, start: 3.5, ramp: 1.5}
    - {joint: RHipRoll, amplitude: 0.06, period: 3.0, start: 3.5, ramp: 1.5}
    - {joint: LAnkleRoll, amplitude: -0.06, period: 3.0, start: 3.5, ramp: 1.5}
    - {joint: RAnkleRoll, amplitude: -0.06, period: 3.0, start: 3.5, ramp: 1.5}
    - {joint: LHipPitch, amplitude: -0.15, bias: -0.15, period: 6.0, phase: -1.5708, start: 4.0, ramp: 2.0}
    - {joint: RHipPitch, amplitude: -0.15, bias: -0.15, period: 6.0, phase: -1.5708, start: 4.0, ramp: 2.0}
    - {joint: LKneePitch, amplitude: 0.3, bias: 0.3, period: 6.0, phase: -1.5708, start: 4.0, ramp: 2.0}
    - {joint: RKneePitch, amplitude: 0.3, bias: 0.3, period: 6.0, phase: -1.5708, start: 4.0, ramp: 2.0}
    - {joint: LAnklePitch, amplitude: -0.15, bias: -0.15, period: 6.0, phase: -1.5708, start: 4.0, ramp: 2.0}
    - {joint: RAnklePitch, amplitude: -0.15, bias: -0.15, period: 6.0, phase: -1.5708, start: 4.0, ramp: 2.0}
    - {joint: LShoulderPitch, amplitude: 0.4, period: 2.5, start: 3.5, ramp: 1.0}
    - {joint: RShoulderPitch, amplitude: 0.4, period: 2.5, phase: 3.1416, start: 3.5, ramp: 1.0}
    - {joint: HeadYaw, amplitude: 0.8, period: 5.0, start: 3.5, ramp: 1.0}
success:
  upright: true
  max_penetration_m: 0.005
  max_self_penetration_m: 0.002
  tracking_writhe_error_max: 0.15
  tracking_start: 3.5
  writhe_min_abs: 0.3
