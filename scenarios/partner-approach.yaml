# partner-moves (scenarios/partner-moves.yaml) with b 19 cm in front of a: out of a's reach, so a
# first steps toward b until b stands 17 cm in front, partner-moves's own distance
# (robots.a.approach, docs/scenarios.md "Approach": the steps sized from the placements), and the
# hold's timeline starts 8.5 s later. examples/partner-steps.yaml takes the same two 2 cm steps,
# written out (robots.a.steps). At 17 cm a's toes come within 5 mm of b's heels: while a steps,
# its held soles' clearance rows to b are left out (docs/holding.md, "The held soles").
# Its robust sweeps: sweep-robust-partner-approach (sweep-robust-partner's draws, b 15-19 cm) and
# sweep-robust-partner-steps (b 17-19.5 cm), its control sweep-robust-partner-steps-control (the
# approach removed); docs/holding.md.
name: partner-approach
description: partner-moves with b 19 cm in front of a, out of its reach (the robust partner sweep misses from 18 cm); a first steps toward b until b stands 17 cm in front, as in partner-moves (robots.a.approach; partner-moves holds within 17.5 cm), then holds b as it crouches, nods, sways and swings its arms; the same hold frozen after the steps loses it.
mode: dynamic
duration: 24.5   # partner-moves's 14 s, its hold timeline 8.5 s later, and 2 s more to re-form the hold after the steps
physics_dt: 0.002
control_dt: 0.02
robots:
  a:
    x: 0.0
    y: 0.0
    yaw: 0.0
    keyframe: stand
    # steps toward b until b stands 17 cm in front: here two 2 cm steps from 0.2 s, sized
    # from the placements (a sweep over b's placement re-sizes them);
    # a stands again and the planning is handed back at 9.0 s (docs/scenarios.md "Approach")
    approach: {partner: b, distance: 0.17}
  b: {x: 0.19, y: 0.0, yaw: 0.0, keyframe: stand, controlled: false}
pairs:
  - name: hold
    paths: [a/l_hand-r_hand, b/head-l_foot]
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 8.5, from_current: true}   # the writhe held where it is while a steps (a's arms stay around b)
      # the center asked high on b's trunk (it settles at c2 = 0.26-0.29, the upper chest):
      # a's left hand then rests on b's shoulder and the hold is closer to b's head end,
      # where b's crouch and nod change the writhe most; the density is the one a reaches there
      - {time: 11.5, writhe: -0.45, center: [0.5, 0.22], density: 0.55}
      # the same target again 2 s later: after the steps a's hands start further round b and the
      # hold re-forms from there (measured: d 0.90 at 12.5 s); the window is judged from 14.5 s
      - {time: 13.5, writhe: -0.45, center: [0.5, 0.22], density: 0.55}
    # a keeps 3 cm clear of b's head: a hand resting on b's shoulder beside it is pinched
    # against the shoulder when b rises and nods back (up to 42 N, measured; the head's
    # centre moves 1.9 cm as HeadPitch goes from 0.35 rad to 0), so the hold never touches it
    contact: {start: 11.5, force: [0.5, 3.0], clear: [Head], clearance: 0.03}
controller:
  writhe_sum_weight: 80.0   # the total writhe's row weighed 8x the default: b moves, and the writhe is judged
comparison:
  frozen: {robot: a, start: 12.0}   # the same run with a's servo targets held from 12.0 s on (b starts moving)
partner_motion:
  # b's feet stay planted. From 12.0 s (partner-moves's 3.5 s):
  # - a crouch forward and rise (period 6 s, two in the hold window): ankles to -1.05 rad,
  #   knees to 1.35, hips to -0.3 (their sum 0 keeps the trunk upright): the shins lean
  #   1.05 rad forward, the thighs 0.3 back, so b's hips and trunk move 6-7.5 cm forward
  #   (away from a, towards the opening between a's hands) and 6 cm down (torso 0.333 ->
  #   0.274 m); ankles beyond -1.05 put b's shins into its soles, knees below 1.35 tip b
  #   forward once a follows it;
  # - a nod with the crouch (HeadPitch to 0.35 rad; beyond it the head meets the chest);
  # - a sway from foot to foot (hip and ankle roll +-0.16 rad in opposite senses, period 3 s);
  # - arm swings outward into a's arms (shoulder roll 0 -> 0.5 rad) and forward and back
  #   (shoulder pitch +-0.4 rad, period 2.5 s).
  # Each entry's group names the joints that move together (the crouch of both legs, each
  # side's sway, each arm): motion_scale scales a whole group (scenarios/sweep-robust-partner.yaml).
  # The two legs crouch as one group: with the feet planted they are one closed chain, and
  # crouched by different factors they roll the pelvis and drag a foot (b alone, 0.81 and
  # 0.96: 12 mm of slip); and this crouch is already b's deepest (ankles at -1.05 rad).
  # No trunk twist: a Nao cannot yaw its trunk with both feet planted - its two HipYawPitch
  # joints are one motor, and their axes' yaw components have opposite signs
  # (models/nao/README.md). No head turn: HeadYaw moves no skeleton point or geom.
  b:
    - {joint: LHipPitch, amplitude: -0.15, bias: -0.15, period: 6.0, phase: -1.5708, start: 12.0, ramp: 2.0, group: crouch}
    - {joint: RHipPitch, amplitude: -0.15, bias: -0.15, period: 6.0, phase: -1.5708, start: 12.0, ramp: 2.0, group: crouch}
    - {joint: LKneePitch, amplitude: 0.675, bias: 0.675, period: 6.0, phase: -1.5708, start: 12.0, ramp: 2.0, group: crouch}
    - {joint: RKneePitch, amplitude: 0.675, bias: 0.675, period: 6.0, phase: -1.5708, start: 12.0, ramp: 2.0, group: crouch}
    - {joint: LAnklePitch, amplitude: -0.525, bias: -0.525, period: 6.0, phase: -1.5708, start: 12.0, ramp: 2.0, group: crouch}
    - {joint: RAnklePitch, amplitude: -0.525, bias: -0.525, period: 6.0, phase: -1.5708, start: 12.0, ramp: 2.0, group: crouch}
    - {joint: HeadPitch, amplitude: 0.175, bias: 0.175, period: 6.0, phase: -1.5708, start: 12.0, ramp: 2.0}
    - {joint: LHipRoll, amplitude: 0.16, period: 3.0, start: 12.0, ramp: 1.5, group: sway_left}
    - {joint: RHipRoll, amplitude: 0.16, period: 3.0, start: 12.0, ramp: 1.5, group: sway_right}
    - {joint: LAnkleRoll, amplitude: -0.16, period: 3.0, start: 12.0, ramp: 1.5, group: sway_left}
    - {joint: RAnkleRoll, amplitude: -0.16, period: 3.0, start: 12.0, ramp: 1.5, group: sway_right}
    - {joint: LShoulderRoll, amplitude: 0.25, bias: 0.25, period: 2.5, start: 12.0, ramp: 1.0, group: arm_left}
    - {joint: RShoulderRoll, amplitude: -0.25, bias: -0.25, period: 2.5, phase: 3.1416, start: 12.0, ramp: 1.0, group: arm_right}
    - {joint: LShoulderPitch, amplitude: 0.4, period: 2.5, start: 12.0, ramp: 1.0, group: arm_left}
    - {joint: RShoulderPitch, amplitude: 0.4, period: 2.5, phase: 3.1416, start: 12.0, ramp: 1.0, group: arm_right}
success:                      # judged over the hold window: from 1 s after the last keyframe to the end
  upright: true
  max_foot_slip_m: 0.01       # from the planned footholds: the 2 cm steps are not slip
  writhe_min_abs: 0.3
  writhe_error_max: 0.1
  center_error_max: 0.1
  density_error_max: 0.15
  contact_fraction_min: 0.8
  contact_force_min: 0.3
  contact_force_max: 5.0
  contact_p95_force_max: 4.0   # the band's top + 1 N (95th percentile of the per-frame means)
  contact_peak_force_max: 6.0  # 2 x the band's top (the largest per-frame mean)
  holder_tilt_max_rad: 0.15      # the holder reaches with its arms, it does not lean on its partner
  max_penetration_m: 0.003
  max_self_penetration_m: 0.002
  max_tangle_jump: 0.5
  no_fallback_after: 1.0
  frozen_min_writhe_error: 0.19   # the peer with a's targets frozen loses the hold (measured 0.206)
  controlled_writhe_error_max: 0.1  # the run itself stays within 0.1 from the freeze on (measured 0.097)
