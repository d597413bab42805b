# fxr render configuration: every key, with its built-in default.
# `fxr render --config configs/render.yaml ...`; unknown keys are errors.
# Colours are linear RGB in [0, 1]; angles in degrees; lengths in metres.

image:
  width: 512
  height: 512
  supersample: 1        # n x n rays a pixel, box-filtered (1-4)
threads: 0              # render threads, 0 = all cores
backend: embree         # embree (the built-in ray tracer) | blender (headless Blender, Cycles CPU)
blender:
  executable: blender   # on PATH, or a path
  samples: 16           # Cycles samples a pixel

camera:
  fov_y_deg: 16         # vertical field of view
  distance: 1.0         # from the face centre (centroid of the 68 landmark vertices)
  target_offset: [0, 0, 0]

lighting:
  ambient: 0.28
  background: [0.18, 0.19, 0.2]
  occlusion:            # ambient occlusion: the ambient (and the shadowless fill) reaching each vertex,
    samples: 16         # rays a vertex (0: off); traced once per renderer on the first picture
    distance: 0.1       # metres a blocker counts within
  lights:               # directional; azimuth 0 = from the camera, > 0 from the image's right;
                        # angle_deg: the light's angular diameter (0: hard shadows)
    - {azimuth_deg: -30, elevation_deg: 25, intensity: 0.7, shadows: true, angle_deg: 12}  # key (a window: soft shadows)
    - {azimuth_deg: 40, elevation_deg: 5, intensity: 0.4, shadows: false}    # fill (soft: no shadow)

palette:                # albedo per material (lips and brows are painted from the landmarks)
  skin: [0.58, 0.36, 0.27]
  skin_dark: [0.16, 0.085, 0.055]   # other end of the random skin-tone range
  lips: [0.42, 0.14, 0.13]
  brow: [0.045, 0.03, 0.02]
  mouth_interior: [0.1, 0.02, 0.02]
  gums: [0.4, 0.1, 0.1]
  teeth: [0.7, 0.66, 0.58]
  sclera: [0.72, 0.68, 0.65]
  iris: [0.1, 0.05, 0.025]
  pupil: [0.01, 0.01, 0.01]
  lashes: [0.02, 0.015, 0.01]
  lash_opacity: 1.0     # scales the lashes' strands, dense at the lid and sparse at the tips (0: no lashes)

randomize:              # per render, from --seed (datagen: from the sample index)
  enabled: false
  light_azimuth_deg: 25     # +- jitter of each light's direction
  light_elevation_deg: 15
  intensity: 0.3            # relative +- jitter of each intensity and the ambient
  skin_tone: true           # skin between palette.skin and palette.skin_dark
  background: true          # random grey, slightly tinted
  camera:                   # what a webcam adds, drawn per render (only while randomize is enabled)
    enabled: true
    exposure_stops: 0.4     # +- stops
    white_balance: 0.08     # +- relative gain of red and of blue
    noise: [0, 3]           # sensor noise sigma range, 8-bit levels
    blur: [0, 0.8]          # Gaussian blur sigma range, pixels
    jpeg_quality: [40, 100] # compression quality range (100: none)
    backdrop_shapes: 6      # soft shapes behind the head, a cluttered room out of focus (0: flat)

gaze:                   # eyeball rotation at eyeLook* = 1
  max_horizontal_deg: 30
  max_up_deg: 25
  max_down_deg: 30
