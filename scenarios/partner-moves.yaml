name: partner-moves
description: Robot a keeps its hold, in contact, while robot b (scripted) crouches 8 cm, sways from foot to foot and swings its arms into a's; a frozen peer shows what the controller adds (paper §IV).
mode: dynamic
duration: 14.0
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
    contact: {start: 3.0, force: [0.5, 3.0]}
partner_motion:
  # b's feet stay planted. From 3.5 s:
  # - a crouch and rise (period 6 s; hip, knee and ankle pitch in the ratio -1 : 2 : -1 keep
  #   the soles flat and the trunk upright): knees bent up to 1.8 rad, the torso 8 cm lower
  #   (0.333 -> 0.254 m, just above the 25 % that counts as a fall);
  # - a sway from foot to foot (hip and ankle roll +-0.16 rad in opposite senses, period 3 s);
  # - arm swings outward into a's arms (shoulder roll 0 -> 0.5 rad) and forward and back
  #   (shoulder pitch +-0.4 rad, period 2.5 s).
  # No trunk twist: a Nao cannot yaw its trunk with both feet planted - its two HipYawPitch
  # joints are one motor, and their axes' yaw components have opposite signs
  # (models/nao/README.md). No head turn: HeadYaw moves no skeleton point or geom.
  b:
    - {joint: LHipPitch, amplitude: -0.45, bias: -0.45, period: 6.0, phase: -1.5708, start: 3.5, ramp: 2.0}
    - {joint: RHipPitch, amplitude: -0.45, bias: -0.45, period: 6.0, phase: -1.5708, start: 3.5, ramp: 2.0}
    - {joint: LKneePitch, amplitude: 0.9, bias: 0.9, period: 6.0, phase: -1.5708, start: 3.5, ramp: 2.0}
    - {joint: RKneePitch, amplitude: 0.9, bias: 0.9, period: 6.0, phase: -1.5708, start: 3.5, ramp: 2.0}
    - {joint: LAnklePitch, amplitude: -0.45, bias: -0.45, period: 6.0, phase: -1.5708, start: 3.5, ramp: 2.0}
    - {joint: RAnklePitch, amplitude: -0.45, bias: -0.45, period: 6.0, phase: -1.5708, start: 3.5, ramp: 2.0}
    - {joint: LHipRoll, amplitude: 0.16, period: 3.0, start: 3.5, ramp: 1.5}
    - {joint: RHipRoll, amplitude: 0.16, period: 3.0, start: 3.5, ramp: 1.5}
    - {joint: LAnkleRoll, amplitude: -0.16, period: 3.0, start: 3.5, ramp: 1.5}
    - {joint: RAnkleRoll, amplitude: -0.16, period: 3.0, start: 3.5, ramp: 1.5}
    - {joint: LShoulderRoll, amplitude: 0.25, bias: 0.25, period: 2.5, start: 3.5, ramp: 1.0}
    - {joint: RShoulderRoll, amplitude: -0.25, bias: -0.25, period: 2.5, phase: 3.1416, start: 3.5, ramp: 1.0}
    - {joint: LShoulderPitch, amplitude: 0.4, period: 2.5, start: 3.5, ramp: 1.0}
    - {joint: RShoulderPitch, amplitude: 0.4, period: 2.5, phase: 3.1416, start: 3.5, ramp: 1.0}
comparison:
  frozen: {robot: a, start: 3.5}   # the same run with a's servo targets held from 3.5 s on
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
  frozen_min_writhe_error: 0.12   # the peer with a's targets frozen drifts further (see README)
  controlled_writhe_error_max: 0.1
