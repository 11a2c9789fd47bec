# TALOS (PAL Robotics), URDF `talos_reduced.urdf` from the `example-robot-data`
# package (BSD-3-Clause package; the TALOS model itself is (c) 2016 PAL Robotics,
# licensed CC BY-NC-ND 3.0). It is loaded from the installed package and never
# copied into this repository.
name: talos
urdf: {example_robot_data: talos_data/robots/talos_reduced.urdf}
# base_link is the URDF base (the pelvis); torso and legs hang from it.
root_link: base_link
# The URDF follows REP 103: x forward, y left, z up.
forward: [1, 0, 0]
up: [0, 0, 1]
end_effectors:
  # Hands: the gripper's fingertips, 15 cm past the gripper mount (gripper_*_base_link,
  # 9.25 cm below the wrist joint past the force-torque sensor) along its axis, between the
  # three fingertips' ends (their links at z = -0.122 m, their collision meshes 3 cm
  # beyond): the closed gripper leans on its fingertips, which would otherwise pass
  # through the surface a mount-centred contact touches.
  LH:
    link: gripper_left_base_link
    offset: [0.0, 0.0, -0.15]
    chain: [arm_left_1_joint, arm_left_2_joint, arm_left_3_joint, arm_left_4_joint,
            arm_left_5_joint, arm_left_6_joint, arm_left_7_joint]
  RH:
    link: gripper_right_base_link
    offset: [0.0, 0.0, -0.15]
    chain: [arm_right_1_joint, arm_right_2_joint, arm_right_3_joint, arm_right_4_joint,
            arm_right_5_joint, arm_right_6_joint, arm_right_7_joint]
  # Feet: the sole frame (left_sole_link / right_sole_link, 10.7 cm below the ankle).
  LF:
    link: left_sole_link
    offset: [0.0, 0.0, 0.0]
    chain: [leg_left_1_joint, leg_left_2_joint, leg_left_3_joint, leg_left_4_joint,
            leg_left_5_joint, leg_left_6_joint]
  RF:
    link: right_sole_link
    offset: [0.0, 0.0, 0.0]
    chain: [leg_right_1_joint, leg_right_2_joint, leg_right_3_joint, leg_right_4_joint,
            leg_right_5_joint, leg_right_6_joint]
# Neutral pose: PAL's "half_sitting" configuration (example-robot-data's
# srdf/talos.srdf): knees bent 0.86 rad, hip and ankle pitch compensating so the
# soles stay level; arms slightly abducted with elbows bent.
neutral:
  torso_2_joint: 0.006761
  arm_left_1_joint: 0.25847
  arm_left_2_joint: 0.173046
  arm_left_3_joint: -0.0002
  arm_left_4_joint: -0.525366
  arm_left_7_joint: 0.1
  arm_right_1_joint: -0.25847
  arm_right_2_joint: -0.173046
  arm_right_3_joint: 0.0002
  arm_right_4_joint: -0.525366
  arm_right_7_joint: 0.1
  leg_left_3_joint: -0.411354
  leg_left_4_joint: 0.859395
  leg_left_5_joint: -0.448041
  leg_left_6_joint: -0.001708
  leg_right_3_joint: -0.411354
  leg_right_4_joint: 0.859395
  leg_right_5_joint: -0.448041
  leg_right_6_joint: -0.001708
