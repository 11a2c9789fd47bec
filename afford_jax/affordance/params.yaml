# Parameters of the support affordance belief functions (afford_jax.affordance).
# Lengths in metres, angles in degrees. Each soft threshold runs from `lo`
# (no evidence for the property) to `hi` (full evidence); see _belief.py.

sampling:
  spacing: 0.025          # grid step of the position samples on each primitive
  n_yaw: 8                # end-effector orientations about the surface normal, in [0, 180)
  max_edges: 64           # boundary polygons are simplified to at most this many edges

horizontal:               # Theta_Horizontal: primitive normal against gravity
  tilt_lo_deg: 25.0       # tilt of the normal from +z at which no evidence is left
  tilt_hi_deg: 10.0       # tilt below which the surface counts as horizontal
  certainty: 0.95         # plane normals from noisy captures are never fully certain

fixed:                    # Theta_Fixed: immobility assumed from the primitive's geometry
  area_lo: 0.05           # m^2; smaller patches (boxes, books) stay uncertain
  area_hi: 0.5            # m^2; furniture-sized patches and larger
  area_certainty: 0.8     # a large movable object remains possible
  extent_lo: 1.0          # m; longer extent is evidence of building structure
  extent_hi: 4.0          # m; floors and walls
  extent_certainty: 0.9

platform:                 # Theta_G-Platform: the effector's footprint fits on the primitive at x
  margin_full: 0.03       # clearance of the footprint to the boundary for full evidence
  fit_certainty: 0.95
  tilt_lo_deg: 30.0       # effector contact axis against the surface normal
  tilt_hi_deg: 10.0
  tilt_certainty: 0.95
  contact_lo: 0.03        # distance of the pose from the plane: no contact beyond this
  contact_hi: 0.01        # in contact below this
  contact_certainty: 0.95

effectors:                # footprint half-sizes along the effector's x and y axes
  hand:
    half_size: [0.04, 0.05]   # palm 0.08 x 0.10 m
    # Working height of the hand above the floor (lowest large horizontal
    # primitive): no evidence below 0.3 m or above 1.6 m, full in 0.5-1.3 m.
    height_band: [0.3, 0.5, 1.3, 1.6]
    height_certainty: 0.95
  foot:
    half_size: [0.125, 0.05]  # sole 0.25 x 0.10 m
    height_band: null         # feet stand on any fixed horizontal surface: no height rule

lam: 0.5                  # default threshold on E(Theta_Support) for the point cloud (eq. 6)
