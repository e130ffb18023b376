name: neck-hold
description: From the holding posture, switch to holding b's neck by interpolating the topology coordinates (paper Fig. 7 bottom).
mode: dynamic
duration: 12.0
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
      - {time: 4.0, writhe: -0.45, center: [0.5, 0.3], density: 0.6}
      - {time: 8.0, writhe: -0.45, center: [0.5, 0.15], density: 0.75}
    # once the arms are up (8 s), a closes its forearms onto b's neck: the head's underside;
    # the forearms come to rest on b's shoulders, and a Nao's forearm and hand weigh about
    # 2.4 N (0.25 kg), so the band allows the two of them resting: 1-5 N. The forearms close
    # from the trunk wrap's height, 3-8 cm out, so they approach at 0.2 m/s (a trunk hold's
    # 0.1 m/s left a's right forearm arriving up to 0.6 s after the window opens on 5 of 65
    # draws of the reach envelope, docs/holding.md "The neck hold's reach")
    contact: {start: 8.0, force: [1.0, 5.0], onto: [Head], approach_speed: 0.2}
success:                      # judged over the hold window: from 1 s after the last keyframe to the end
  upright: true
  max_foot_slip_m: 0.01
  neck_hold: true
  writhe_min_abs: 0.3
  writhe_error_max: 0.1
  center_error_max: 0.1        # a neck hold's c2 grows with the partner's size: 0.214 (x0.9) to 0.247 (x1.1);
                               # a chest hold's 0.303-0.343 (docs/holding.md "The neck hold's reach")
  density_error_max: 0.15
  contact_fraction_min: 0.8
  contact_force_min: 0.3
  contact_force_max: 5.0
  contact_p95_force_max: 6.0   # the band's top + 1 N (95th percentile of the per-frame means)
  contact_peak_force_max: 10.0  # 2 x the band's top (the largest per-frame mean)
  holder_tilt_max_rad: 0.15      # the holder reaches with its arms, it does not lean on its partner
  max_penetration_m: 0.003
  max_self_penetration_m: 0.002
  max_tangle_jump: 0.5
  no_fallback_after: 1.0
