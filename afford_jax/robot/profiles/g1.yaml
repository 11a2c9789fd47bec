# Unitree G1 (29 DoF, rev 1.0), URDF `g1_29dof_rev_1_0.urdf` from the `example-robot-data`
# package (g1_description, BSD-3-Clause, upstream unitreerobotics/unitree_ros). It is loaded
# from the installed package and never copied into this repository.
name: g1
urdf: {example_robot_data: g1_description/urdf/g1_29dof_rev_1_0.urdf}
# pelvis is the URDF base; legs and waist hang from it.
root_link: pelvis
# The URDF follows REP 103: x forward, y left, z up.
forward: [1, 0, 0]
up: [0, 0, 1]
end_effectors:
  # Palm centre: the middle of the rubber hand mesh's bounding box (x 0..0.132 along the
  # hand, y -0.048..0.019 across it, z -0.043..0.064), in the hand frame (*_rubber_hand,
  # fixed 4.15 cm past the wrist yaw joint); the right hand mirrors y.
  LH:
    link: left_rubber_hand
    offset: [0.066, -0.0146, 0.0103]
    chain: [left_shoulder_pitch_joint, left_shoulder_roll_joint, left_shoulder_yaw_joint,
            left_elbow_joint, left_wrist_roll_joint, left_wrist_pitch_joint,
            left_wrist_yaw_joint]
  RH:
    link: right_rubber_hand
    offset: [0.066, 0.0146, 0.0103]
    chain: [right_shoulder_pitch_joint, right_shoulder_roll_joint, right_shoulder_yaw_joint,
            right_elbow_joint, right_wrist_roll_joint, right_wrist_pitch_joint,
            right_wrist_yaw_joint]
  # Sole centre: the middle of the foot mesh's footprint (x -0.066..0.142, y +-0.038) on its
  # lowest plane (z = -0.0354), in the ankle roll frame (*_ankle_roll_link).
  LF:
    link: left_ankle_roll_link
    offset: [0.0383, 0.0, -0.0354]
    chain: [left_hip_pitch_joint, left_hip_roll_joint, left_hip_yaw_joint, left_knee_joint,
            left_ankle_pitch_joint, left_ankle_roll_joint]
  RF:
    link: right_ankle_roll_link
    offset: [0.0383, 0.0, -0.0354]
    chain: [right_hip_pitch_joint, right_hip_roll_joint, right_hip_yaw_joint, right_knee_joint,
            right_ankle_pitch_joint, right_ankle_roll_joint]
# The pose model's synthetic walks are ARMAR-4's retargeted to this size: strides, crouches,
# lifts, soles, stair rises and the tables' heights and distances scaled by the ratio of the
# neutral root heights (0.780 m / 1.004 m; afford_jax.posemodel).
demo_scale: 0.777
# Support affordances of this robot's palm and sole (afford_jax/affordance/params.yaml's
# `effectors`): the rubber hand's palm is about 0.06 x 0.08 m, the sole 0.21 x 0.075 m; the
# hand's working height band is ARMAR-4's (0.3, 0.5, 1.3, 1.6 m) scaled by demo_scale.
affordance:
  hand:
    half_size: [0.03, 0.04]
    height_band: [0.23, 0.39, 1.01, 1.24]
  foot:
    half_size: [0.104, 0.037]
# Neutral standing pose (joint -> rad, others 0). Knees bent 0.4 rad (a straight knee is an
# IK singularity) with hip and ankle pitch -0.2 rad each, so the soles stay level (the hip
# roll's and the knee's fixed -/+0.1749 rad tilts cancel); at 0 the elbows are bent a right
# angle with the forearms forward: here 1.0 rad lowers them, the arms slightly abducted.
neutral:
  left_hip_pitch_joint: -0.2
  left_knee_joint: 0.4
  left_ankle_pitch_joint: -0.2
  right_hip_pitch_joint: -0.2
  right_knee_joint: 0.4
  right_ankle_pitch_joint: -0.2
  left_shoulder_roll_joint: 0.15
  left_elbow_joint: 1.0
  right_shoulder_roll_joint: -0.15
  right_elbow_joint: 1.0
