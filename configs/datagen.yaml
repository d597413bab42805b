# fxr datagen configuration: every key, with its built-in default.
# `fxr datagen --config configs/datagen.yaml`; unknown keys are errors.
# Relative paths are relative to this file. Angles in degrees.

count: 30000
seed: 1
image_size: 256          # renders are square
landmarks: detector      # /landmarks from dlib on the render (detector) or the mesh (projected)
face_box: detector       # the box the 68-point predictor starts from: dlib's detector, or
                         # one derived from the projected landmarks (projected: no detection)
max_attempts: 8          # draws per sample when the detector misses (counted in /attempts)
detect_face_px: 100      # scale renders so the face is this wide for detection: dlib's
                         # window is 80 px; at 256 px (faces ~160 px) this is 0.62x, 24%
                         # faster than 0.75x with the same miss rate

alignment:
  size: 128              # the network's frame
  margin: 0.1            # template margin, fraction of the frame
  all_points: false      # fit the similarity on all 68 points instead of the rigid ones

pose:                    # natural head poses
  source: parametric     # parametric | bank
  yaw: {mean: 0, sigma: 18, limit: 45}     # truncated normal: |x - mean| <= limit
  pitch: {mean: 0, sigma: 10, limit: 30}
  roll: {mean: 0, sigma: 6, limit: 20}
  # bank: poses.csv      # yaw,pitch,roll rows (fxr poses estimate); limits above still apply
  bank_jitter_deg: 2

expression:
  max_active: 5
  neutral_fraction: 0.05            # samples with no active target
  count_weights: [1, 1, 1, 1, 1]    # relative P(n active), n = 1..max_active
  min_value: 0.05                   # active weights uniform in [min_value, 1]
  reasonable: reasonable.yaml       # the Reasonable Array (exclusions, dependencies)
  # Shapes a face moves together, drawn as one (built-in default: none): a brow
  # raise lifts the brows' inner and outer parts on both sides, where one draw at
  # a time makes "outer alone" the network's reading of a whole brow rising
  # (cap12's browInnerUp std 0.02 against 0.05-0.07 with this set; docs/datasets.md).
  # Comma-separated sets of '+'-joined names (blanks and line breaks around them
  # are ignored: `together: >-` may fold a long list over lines); names the
  # character lacks are left out with a warning.
  together: browInnerUpLeft+browInnerUpRight+browOuterUpLeft+browOuterUpRight
  together_fraction: 0.25           # samples drawn from a set (0: none)
  together_spread: 0.4              # each member: the set's weight times U(spread, 1)

identity:                # closing the synthetic-to-real gap (design brief)
  sigma: 1.0             # random ICT identities c_i ~ N(0, sigma); 0 keeps the character's face
  every: 50              # a new identity every this many samples
  generic_scale: 0.0     # model-free variation: per-region landmark scale jitter (fraction)
  generic_offset: 0.0    # and offset jitter (pixels of the 128 frame)

render:                  # as configs/render.yaml (image size comes from image_size)
  randomize:
    enabled: true        # light, skin tone and background vary per sample
  # lighting.lights: render.yaml's, with hard shadows (angle_deg 0) here: soft ones
  # read franck's jaw worse once calibrated on them (docs/datasets.md)
