# ARMAR-4 (KIT), URDF from the `armar` package (armar.urdf_provider, "armar4").
# The URDF is licensed CC BY-NC 4.0 and is never copied into this repository.
name: armar4
urdf: {armar: armar4}
# `root` hangs from the URDF base `world` by a fixed joint, 1.023 m up, unrotated.
root_link: root
# In the URDF the robot faces -y and its left side is +x (checked by FK at q = 0).
forward: [0, -1, 0]
up: [0, 0, 1]
end_effectors:
  # Palm centre: midway between the wrist frame (arm*_wri2) and the middle-finger
  # base (hand*_finger_middle1) at q = 0, on the hand's mid-plane, in the wrist frame.
  LH:
    link: arml_wri2
    offset: [0.0457, 0.0049, -0.0023]
    chain: [arml_sho1_joint, arml_sho2_joint, arml_sho3_joint, arml_sho4_joint,
            arml_elb1_joint, arml_elb2_joint, arml_wri1_joint, arml_wri2_joint]
  RH:
    link: armr_wri2
    offset: [0.0456, 0.0051, 0.0015]
    chain: [armr_sho1_joint, armr_sho2_joint, armr_sho3_joint, armr_sho4_joint,
            armr_elb1_joint, armr_elb2_joint, armr_wri1_joint, armr_wri2_joint]
  # Sole centre: centre of the foot mesh's footprint (x under the ankle, y midway
  # between heel y = 0.065 and toe y = -0.16), on the mesh's lowest plane (z = 0 at
  # q = 0), in the ankle frame (leg*_ank2).
  LF:
    link: legl_ank2
    offset: [-0.0894, 0.0, 0.0307]
    chain: [legl_hip1_joint, legl_hip2_joint, legl_hip3_joint, legl_knee_joint,
            legl_ank1_joint, legl_ank2_joint]
  RF:
    link: legr_ank2
    offset: [0.0894, 0.0, -0.0307]
    chain: [legr_hip1_joint, legr_hip2_joint, legr_hip3_joint, legr_knee_joint,
            legr_ank1_joint, legr_ank2_joint]
# Neutral standing pose (joint -> rad, others 0). Knees bent 0.4 rad (a straight
# knee is an IK singularity); the skewed hip triple and ankle pitch were solved so
# that each sole stays level and straight under its hip (both soles end at the same
# height). Arms hang slightly abducted (sho3) with elbows bent 0.3 rad.
neutral:
  legl_hip1_joint: 0.12418
  legl_hip2_joint: 0.10968
  legl_hip3_joint: 0.12417
  legl_knee_joint: 0.4
  legl_ank1_joint: 0.19721
  legr_hip1_joint: 0.12419
  legr_hip2_joint: 0.10968
  legr_hip3_joint: 0.12417
  legr_knee_joint: 0.4
  legr_ank1_joint: 0.1972
  arml_sho3_joint: 0.1
  arml_elb1_joint: 0.3
  armr_sho3_joint: 0.1
  armr_elb1_joint: 0.3
