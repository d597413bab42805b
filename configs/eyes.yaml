# The eye module's training set (fxr train-module --module eyes): renders with
# the detector's landmarks, as configs/datagen.yaml makes them, plus grey crops
# of both eyes cut by those landmarks exactly as retarget cuts a video frame's.
# Most samples start from one of the eye's targets (at a uniform weight) so
# that blinks, looks, squints and wide eyes are all common; a fifth of the
# others are neutral, so an open eye looking ahead reads 0. Keys not given
# take configs/datagen.yaml's defaults.
#   fxr datagen --config configs/eyes.yaml -o data/eye_crops.h5   (~10k, ~3 min on 2 cores)

count: 10000
seed: 4
landmarks: detector
crops: eyes              # eye_right, eye_left (mirrored into a right eye)
crop_size: 48            # pixels a side

expression:
  reasonable: reasonable.yaml
  boost: eyeBlinkLeft,eyeBlinkRight,eyeLookInLeft,eyeLookInRight,eyeLookOutLeft,eyeLookOutRight,eyeLookUpLeft,eyeLookUpRight,eyeLookDownLeft,eyeLookDownRight,eyeSquintLeft,eyeSquintRight,eyeWideLeft,eyeWideRight
  boost_fraction: 0.7    # samples that start from one of boost's targets
  neutral_fraction: 0.2  # of the others, with no active target
