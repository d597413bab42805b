# Opens an fxr character in Blender's own glTF importer and prints what Blender
# sees, one `key=value` per line, for tests/test_blender.sh to compare.
# Usage: blender -b --factory-startup -P scripts/blender_check_glb.py -- file.glb
import sys

import numpy

numpy.bool = bool  # Blender 3.4's importer uses np.bool, gone in Debian's numpy 1.24

import bpy

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
print("fxr_check meshes=%d" % len(meshes))
for o in meshes:
    keys = o.data.shape_keys.key_blocks if o.data.shape_keys else []
    print("fxr_check vertices=%d" % len(o.data.vertices))
    print("fxr_check shape_keys=%d" % len(keys))
    print("fxr_check names=%s" % ",".join(k.name for k in keys))
    # Largest displacement of jawOpen, in metres, as Blender reads it.
    if "jawOpen" in keys:
        basis, jaw = keys[0], keys["jawOpen"]
        d = max((jaw.data[i].co - basis.data[i].co).length for i in range(len(basis.data)))
        print("fxr_check jawOpen_max=%.6f" % d)
