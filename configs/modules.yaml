# The image modules' training set (fxr train-module): renders with the
# detector's landmarks, as configs/datagen.yaml makes them, plus grey crops of
# the cheeks and the nose cut by those landmarks exactly as retarget cuts a
# video frame's. Most samples start from a puff or a sneer (at a uniform
# weight) so that each is common enough to learn; nine twentieths are shapes
# drawn together: both cheeks puffed, and a smile's or a lip press's shapes,
# what a puff or a sneer must not be read from. Keys not given take configs/datagen.yaml's defaults.
#   fxr datagen --config configs/modules.yaml -o data/crops.h5   (30k, ~5 min on 2 cores)

# 30k samples since 2026-12-25 (15k before): on the same 1,350 held-out
# renders, puff R2 0.67 / 0.73 -> 0.75 / 0.79 (right / left), lip 0.63 /
# 0.67 -> 0.69 / 0.74, sneer (10 epochs, as many steps as 20 on 15k) 0.73
# / 0.69 -> 0.75 / 0.72; the modules step takes twice as long
# (docs/modules.md, "More renders").
count: 30000
seed: 3
landmarks: detector
crops: cheeks,nose       # eyes, cheeks, nose (any of them; eyes and cheeks: both sides)
crop_size: 64            # pixels a side (48 until 2026-12-24; with the both-cheeks set
                         # below the puff's test-split R2 0.48 / 0.56 -> 0.56 / 0.61, at
                         # twice the training time; docs/modules.md)

expression:
  reasonable: reasonable.yaml
  boost: cheekPuffLeft,cheekPuffRight,noseSneerLeft,noseSneerRight
  boost_fraction: 0.6    # of the samples not drawn from a set: start from one of boost's targets
  neutral_fraction: 0.4  # of the others, with no active target: a resting face must read 0
  # A broad smile bares the upper teeth below the nose, as ICT's sneer does,
  # and a laugh lifts the cheeks; pressed lips bulge them. With these seldom in
  # the set the modules learnt the teeth and the bulge: cap12's broad smile
  # read noseSneerRight 0.39 (its mean 0.27 where the smile is above 0.3), and
  # ICT's own mouthPress, head pitched 15 degrees, cheekPuff 0.6. Drawn as sets
  # (a smile's corners with the cheeks, with and without the jaw open; with
  # the upper lips and the jaw open; the upper lips alone; the lips pressed),
  # they leave the modules the nose and the cheek to read (docs/modules.md).
  # A real press comes with the chin raised and the lips rolled in: with the
  # press alone in the set, cap12's pressed lips (23 s) read cheekPuffLeft up
  # to 0.71; with the press and the chin, the press and the rolled lips, and
  # the chin and the rolled lips too, 0.08. 15k samples instead of 12k keep
  # as many puffs and sneers, and each set as many samples (docs/modules.md,
  # 2026-12-24). Both cheeks puffed, as a person puffs them: every such sample
  # is a puffed crop on each side (one network on a lower cheek crop, tried:
  # R2 0.60 / 0.54 -> 0.62 / 0.64 with this set).
  together: cheekPuffLeft+cheekPuffRight,mouthSmileLeft+mouthSmileRight+cheekSquintLeft+cheekSquintRight+jawOpen,mouthSmileLeft+mouthSmileRight+cheekSquintLeft+cheekSquintRight,mouthUpperUpLeft+mouthUpperUpRight+mouthSmileLeft+mouthSmileRight+jawOpen,mouthUpperUpLeft+mouthUpperUpRight,mouthPressLeft+mouthPressRight,mouthPressLeft+mouthPressRight+mouthShrugLower,mouthPressLeft+mouthPressRight+mouthRollLower+mouthRollUpper,mouthShrugLower+mouthRollLower+mouthRollUpper
  together_fraction: 0.45 # 5% for each set
  together_spread: 0.4
