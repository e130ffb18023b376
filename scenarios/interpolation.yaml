name: interpolation
description: From holding b's trunk to holding b's neck, by topology-coordinate interpolation against joint-space interpolation of the same two keyframes (paper Fig. 8).
# The two keyframes are the postures the controller reached in `holding` and `neck-hold`
# (kinematic runs): close in joint space, but a straight line between them sweeps a's
# forearms through b's upper arms. The main run interpolates the topology coordinates,
# from those measured at the first keyframe to the neck-hold target that produced the
# second keyframe, through the controller; `comparison.joint_space` is the joint-space
# line between the two keyframes, over the same time. Four routes run in one process
# (metrics.json comparison.<route>):
#   joint_space              the raw line, set on the configuration (the paper's peer)
#   joint_space_constrained  the same line as the target of a joint-tracking objective in
#                            the controller's QP, no writhe objective and no sigma rows:
#                            only the distance rows, feet, balance and joint limits
#   topology_paper           the topology route with the paper's constraints only: sigma
#                            on the controlled pair's entries (eq. 7 as written), no
#                            robot-robot or self distance rows
#   topology                 the main run: the full controller
mode: kinematic
duration: 6.0
control_dt: 0.02
robots:
  a:
    x: 0.0
    y: 0.0
    keyframe: stand
    joints: {LShoulderPitch: 0.3605, LShoulderRoll: 0.289, LElbowYaw: -1.844, LElbowRoll: -0.6563, LWristYaw: -0.0354,
             RShoulderPitch: 0.9354, RShoulderRoll: -0.0966, RElbowYaw: 1.3892, RElbowRoll: 0.2878, RWristYaw: -0.0737}
  b: {x: 0.17, y: 0.0, keyframe: stand, controlled: false}
pairs:
  - name: hold
    paths: [a/l_hand-r_hand, b/head-l_foot]
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 0.5, from_current: true}
      - {time: 4.0, writhe: -0.45, center: [0.5, 0.15], density: 0.75}
    # kinematic: no forces to regulate; from 4 s a's forearms close onto b's head's underside until they touch
    contact: {start: 4.0, onto: [Head]}
comparison:
  joint_space:
    robot: a
    start: 0.5
    end: 4.0
    to: {LShoulderPitch: -0.2508, LShoulderRoll: -0.1103, LElbowYaw: -1.9833, LElbowRoll: -0.4956, LWristYaw: -0.1548,
         RShoulderPitch: -0.2676, RShoulderRoll: -0.1772, RElbowYaw: 1.3598, RElbowRoll: 0.1431, RWristYaw: 0.0139}
  main: topology
  peers:
    joint_space: {line: raw}
    joint_space_constrained:
      line: tracked
      overrides: {controller.writhe_weight: 0.0, controller.writhe_sum_weight: 0.0, constraints.writhe_bound: false,
                  "pairs[0].contact": null}   # the peers compare routes: no closing onto b's neck
    topology_paper:
      overrides: {constraints.sigma_all_pairs: false, constraints.robot_distance: false, constraints.self_distance: false,
                  "pairs[0].contact": null}
success:                      # judged over the hold window: from 1 s after the last keyframe to the end
  neck_hold: true
  center_error_max: 0.09
  max_penetration_m: 0.005
  max_tangle_jump: 0.5
  writhe_error_max: 0.1
  joint_space_min_penetration_m: 0.01
  joint_space_min_tangle_jump: 0.5
