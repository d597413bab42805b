# Imports a `fxr retarget --glb` file in Blender's glTF importer and prints
# what its animation drives, one `key=value` per line, for
# tests/cli_retarget.sh to compare with the CSV.
# Usage: blender -b --factory-startup -P scripts/blender_check_animation.py -- file.glb KEY...
import sys

import numpy

numpy.bool = bool  # Blender 3.4's importer uses np.bool, gone in Debian's numpy 1.24

import bpy

args = sys.argv[sys.argv.index("--") + 1:]
path, picks = args[0], [int(k) for k in args[1:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)
mesh = next(o for o in bpy.data.objects if o.type == "MESH")
keys = mesh.data.shape_keys
action = keys.animation_data.action if keys and keys.animation_data else None
print("fxr_check shape_key_curves=%d" % (len(action.fcurves) if action else 0))
if action:
    lo, hi = action.frame_range
    print("fxr_check frame_range=%d,%d" % (round(lo), round(hi)))
pivot = bpy.data.objects.get("head_pivot")
print("fxr_check pivot_animated=%d" % (1 if pivot and pivot.animation_data and pivot.animation_data.action else 0))
# The jawOpen curve: one keyframe per key fxr wrote, with its values.
curve = next((c for c in action.fcurves if 'key_blocks["jawOpen"]' in c.data_path), None) if action else None
if curve:
    print("fxr_check jaw_keys=%d" % len(curve.keyframe_points))
    print("fxr_check jaw_values=%s" % ",".join("%.4f" % curve.keyframe_points[k].co[1] for k in picks))
