# The Reasonable Array for the ICT-FaceKit blendshapes: which targets may NOT be
# active together (the paper's hand-made pairwise table, stored as exceptions,
# since most pairs are fine). Used by the expression sampler and by inference
# post-processing (the smaller weight of an unreasonable active pair is zeroed).
# Names must exist in the character; anything else is an error.

exclusive_pairs:
  # One brow cannot be lowered and raised at once.
  - [browDownLeft, browInnerUpLeft]
  - [browDownLeft, browOuterUpLeft]
  - [browDownRight, browInnerUpRight]
  - [browDownRight, browOuterUpRight]
  # An eye is closed or wide open, not both; squinting narrows what wide opens.
  - [eyeBlinkLeft, eyeWideLeft]
  - [eyeBlinkRight, eyeWideRight]
  - [eyeSquintLeft, eyeWideLeft]
  - [eyeSquintRight, eyeWideRight]
  # One eye looks one way: in vs out, up vs down.
  - [eyeLookInLeft, eyeLookOutLeft]
  - [eyeLookInRight, eyeLookOutRight]
  - [eyeLookUpLeft, eyeLookDownLeft]
  - [eyeLookUpRight, eyeLookDownRight]
  # Both eyes turn together (conjugate gaze): the left eye looking in goes with
  # the right eye looking out; both in (crossed) or both out (diverging) is not
  # a natural expression, nor one eye up while the other looks down.
  - [eyeLookInLeft, eyeLookInRight]
  - [eyeLookOutLeft, eyeLookOutRight]
  - [eyeLookUpLeft, eyeLookDownRight]
  - [eyeLookDownLeft, eyeLookUpRight]
  # The jaw and the mouth shift to one side at a time.
  - [jawLeft, jawRight]
  - [mouthLeft, mouthRight]
  # A lip corner is pulled up (smile) or down (frown), not both.
  - [mouthSmileLeft, mouthFrownLeft]
  - [mouthSmileRight, mouthFrownRight]
  # Pucker and funnel push the lips forward and together; stretch and smile pull
  # the corners apart.
  - [mouthPucker, mouthStretchLeft]
  - [mouthPucker, mouthStretchRight]
  - [mouthPucker, mouthSmileLeft]
  - [mouthPucker, mouthSmileRight]
  - [mouthFunnel, mouthStretchLeft]
  - [mouthFunnel, mouthStretchRight]
  # Pressed lips and puffed cheeks both need a closed mouth.
  - [mouthPressLeft, jawOpen]
  - [mouthPressRight, jawOpen]
  - [cheekPuffLeft, jawOpen]
  - [cheekPuffRight, jawOpen]
  # A lip rolled in cannot also be raised (upper) or pulled down (lower).
  - [mouthRollUpper, mouthUpperUpLeft]
  - [mouthRollUpper, mouthUpperUpRight]
  - [mouthRollLower, mouthLowerDownLeft]
  - [mouthRollLower, mouthLowerDownRight]

# Sets in which every pair is unreasonable (shorthand for many pairs). The ICT
# set needs none beyond the pairs above.
exclusive_groups: []

# Dependencies: `a: b` means weight(a) <= weight(b). ICT's mouthClose is a
# corrective that closes the lips of an open jaw; alone it pushes the lower lip
# up through the upper one (design brief).
requires:
  mouthClose: jawOpen
