# Landmark regions, groups and the region (or group) each blendshape is read
# from: the structure of the `conv` and `full` networks (paper, section 3.4).
# Written for ICT-FaceKit's 53 ARKit-style targets over the iBUG 68 points;
# ARKit's single browInnerUp / cheekPuff and tongueOut serve other characters
# (a name the character lacks is skipped; one it has that is not here is an error).
# Left/right are the SUBJECT's (the character's), as in the target names: the
# subject's left eye is iBUG 42-47, on the image's right.
# The order of regions and groups is the order of the network's tensors.

regions:
  eyebrow_left: [22, 23, 24, 25, 26]
  eyebrow_right: [17, 18, 19, 20, 21]
  eye_left: [42, 43, 44, 45, 46, 47]
  eye_right: [36, 37, 38, 39, 40, 41]
  nose: [27, 28, 29, 30]                  # the bridge
  nostril: [31, 32, 33, 34, 35]
  teeth: [60, 61, 62, 63, 64, 65, 66, 67]  # the inner lip contour
  lips: [48, 49, 50, 51, 52, 53, 54, 55, 56, 57, 58, 59]  # the outer lip contour
  # The jaw contour (0-16) is in no region, as in the paper: it is the points
  # whose convention differs most between a mesh and a detector (design brief),
  # and the chin's motion is also in the lips. The `none` variant sees it.

groups:
  mouth: [lips, teeth]
  nose_area: [nose, nostril]

targets:
  browDownLeft: eyebrow_left
  browDownRight: eyebrow_right
  browInnerUpLeft: eyebrow_left
  browInnerUpRight: eyebrow_right
  browInnerUp: eyebrow_left      # ARKit's one inner raise (ICT splits it): a symmetric shape, one brow reads it
  browOuterUpLeft: eyebrow_left
  browOuterUpRight: eyebrow_right
  cheekPuffLeft: mouth           # ICT's puff mostly moves the mouth corners
  cheekPuffRight: mouth
  cheekPuff: mouth               # ARKit's one puff (ICT splits it)
  cheekSquintLeft: eye_left      # the raised cheek shows only as the lower lid rising
  cheekSquintRight: eye_right
  eyeBlinkLeft: eye_left
  eyeBlinkRight: eye_right
  eyeLookDownLeft: eye_left      # gaze moves the lids a little; the gaze module does the rest
  eyeLookDownRight: eye_right
  eyeLookInLeft: eye_left
  eyeLookInRight: eye_right
  eyeLookOutLeft: eye_left
  eyeLookOutRight: eye_right
  eyeLookUpLeft: eye_left
  eyeLookUpRight: eye_right
  eyeSquintLeft: eye_left
  eyeSquintRight: eye_right
  eyeWideLeft: eye_left
  eyeWideRight: eye_right
  jawForward: mouth              # the jaw moves both lip contours; no jaw region
  jawLeft: mouth
  jawOpen: mouth
  jawRight: mouth
  mouthClose: mouth
  mouthDimpleLeft: mouth
  mouthDimpleRight: mouth
  mouthFrownLeft: mouth
  mouthFrownRight: mouth
  mouthFunnel: mouth
  mouthLeft: mouth
  mouthLowerDownLeft: mouth
  mouthLowerDownRight: mouth
  mouthPressLeft: mouth
  mouthPressRight: mouth
  mouthPucker: mouth
  mouthRight: mouth
  mouthRollLower: mouth
  mouthRollUpper: mouth
  mouthShrugLower: mouth
  mouthShrugUpper: mouth
  mouthSmileLeft: mouth
  mouthSmileRight: mouth
  mouthStretchLeft: mouth
  mouthStretchRight: mouth
  mouthUpperUpLeft: mouth
  mouthUpperUpRight: mouth
  noseSneerLeft: nose_area       # wrinkles the nose and lifts the nostrils
  noseSneerRight: nose_area
  tongueOut: mouth               # ARKit (ICT has none)
