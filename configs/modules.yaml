# The image modules' training set (fxr train-module): renders with the
# detector's landmarks, as configs/datagen.yaml makes them, plus grey crops of
# the cheeks and the nose cut by those landmarks exactly as retarget cuts a
# video frame's, and half the samples starting from a puff or a sneer (at a
# uniform weight) so that each is common enough to learn. Keys not given take
# configs/datagen.yaml's defaults.
#   fxr datagen --config configs/modules.yaml -o data/crops.h5   (~10k, ~2 min on 2 cores)

count: 10000
seed: 3
landmarks: detector
crops: cheeks,nose       # eyes, cheeks, nose (any of them; eyes and cheeks: both sides)
crop_size: 48            # pixels a side

expression:
  reasonable: reasonable.yaml
  boost: cheekPuffLeft,cheekPuffRight,noseSneerLeft,noseSneerRight
  boost_fraction: 0.5    # samples that start from one of boost's targets
  neutral_fraction: 0.3  # of the others, with no active target: a resting face must read 0
