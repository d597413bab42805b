# How to prepare a character for `fxr character import --gltf`, shown on ICT:
# headless Blender re-meshes it the way another tool would hand one over
# (Decimate: another vertex count, order and faces), carries the shape keys
# over from the nearest original vertex of the same material, leaves out
# ICT's helper meshes, renames the materials as another rig would (Skin,
# Eyeball, Iris, Lashes, ...) and some shape keys (PascalCase, ICT's _L/_R, a
# prefix, one the import does not know), drops two, and exports GLB with the
# shape keys as morph targets (export_morph). The tests' second character.
# blender -b --factory-startup --python-exit-code 1 --python scripts/remesh_character.py -- IN.glb OUT.glb [RATIO]
import math
import sys

import bpy
import numpy

numpy.bool = bool  # Blender 3.4's glTF importer uses np.bool, gone in numpy 1.24
from mathutils import kdtree

args = sys.argv[sys.argv.index("--") + 1:]
src, dst = args[:2]
ratio = float(args[2]) if len(args) > 2 else 0.6  # faces kept, as a fraction of the original's
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=src)
orig = next(o for o in bpy.context.scene.objects if o.type == "MESH")
me = orig.data

# Material renames; helpers (drawn transparent) are dropped.
rename = {"face": "Skin", "head_neck": "Skin", "mouth_socket": "MouthInterior", "eye_socket_left": "EyeSocket",
          "eye_socket_right": "EyeSocket", "gums_tongue": "Tongue", "teeth": "Teeth", "sclera_left": "Eyeball",
          "sclera_right": "Eyeball", "iris_left": "Iris", "iris_right": "Iris", "eyelashes_left": "Lashes",
          "eyelashes_right": "Lashes"}
keep = [i for i, m in enumerate(me.materials) if m.name.split(".")[0] in rename]

# The original's vertex -> material, and its shape keys' deltas.
vmat = [-1] * len(me.vertices)
for p in me.polygons:
    for v in p.vertices:
        vmat[v] = p.material_index
basis = [v.co.copy() for v in me.vertices]
keys = [(kb.name, [kb.data[i].co - basis[i] for i in range(len(basis))]) for kb in me.shape_keys.key_blocks[1:]]
trees = {}
for m in set(vmat):
    ids = [i for i, x in enumerate(vmat) if x == m]
    t = kdtree.KDTree(len(ids))
    for i in ids:
        t.insert(basis[i], i)
    t.balance()
    trees[m] = t

# The copy: no shape keys, helpers removed, decimated.
new = orig.copy()
new.data = me.copy()
bpy.context.scene.collection.objects.link(new)
new.shape_key_clear()
bpy.context.view_layer.objects.active = new
bpy.ops.object.mode_set(mode="EDIT")
bpy.ops.mesh.select_all(action="DESELECT")
bpy.ops.object.mode_set(mode="OBJECT")
for p in new.data.polygons:
    p.select = p.material_index not in keep
bpy.ops.object.mode_set(mode="EDIT")
bpy.ops.mesh.delete(type="FACE")
bpy.ops.mesh.select_all(action="SELECT")
bpy.ops.mesh.delete_loose()
bpy.ops.object.mode_set(mode="OBJECT")
if ratio > 1:  # more faces than the original: subdivide once (x6 triangles), then decimate
    sub = new.modifiers.new("subdivide", "SUBSURF")
    sub.subdivision_type = "SIMPLE"
    sub.levels = 1
    bpy.ops.object.modifier_apply(modifier="subdivide")
    ratio /= 6
dec = new.modifiers.new("decimate", "DECIMATE")
dec.ratio = ratio
dec.use_collapse_triangulate = True
bpy.ops.object.modifier_apply(modifier="decimate")

nmat = [-1] * len(new.data.vertices)
for p in new.data.polygons:
    for v in p.vertices:
        nmat[v] = p.material_index
new.shape_key_add(name="Basis")
named = {"mouthSmileLeft": "MouthSmileLeft", "mouthSmileRight": "MouthSmileRight", "eyeBlinkLeft": "eyeBlink_L",
         "eyeBlinkRight": "eyeBlink_R", "jawOpen": "ARKit_jawOpen", "browDownLeft": "Brow_Angry_L"}
dropped = {"mouthDimpleLeft", "mouthDimpleRight"}
nearest = [trees[nmat[i]].find(v.co)[1] if nmat[i] in trees else 0 for i, v in enumerate(new.data.vertices)]
for name, deltas in keys:
    if name in dropped:
        continue
    kb = new.shape_key_add(name=named.get(name, name), from_mix=False)
    for i, v in enumerate(new.data.vertices):
        kb.data[i].co = v.co + deltas[nearest[i]]
for m in new.data.materials:
    m.name = rename.get(m.name.split(".")[0], m.name)  # unused slots are not exported

# The skin textured as a studio's head is: coordinates projected about the
# head's vertical axis (u around, v up; the seam at the back), a base colour
# image of two near skin tones (the character's right half, u < 0.5, a
# little redder) in the Principled BSDF, packed so the GLB carries it.
w, h = 128, 64
img = bpy.data.images.new("SkinColour", w, h)
px = numpy.empty((h, w, 4), numpy.float32)
px[:, : w // 2] = (0.62, 0.36, 0.28, 1)
px[:, w // 2:] = (0.55, 0.38, 0.30, 1)
img.pixels = px.ravel()
img.file_format = "PNG"
img.pack()
zs = [v.co.z for v in new.data.vertices]  # Blender's z is up after the import, the face towards -y
lo, hi = min(zs), max(zs)
uv = new.data.uv_layers.new(name="UVMap")
for loop in new.data.loops:
    c = new.data.vertices[loop.vertex_index].co
    uv.data[loop.index].uv = (0.5 + math.atan2(c.x, -c.y) / (2 * math.pi), (c.z - lo) / (hi - lo))
for skin in (m for m in new.data.materials if m.name.startswith("Skin")):  # Skin, Skin.001 (face, head_neck)
    skin.use_nodes = True
    nodes = skin.node_tree.nodes
    bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = img
    skin.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])

bpy.data.objects.remove(orig)
new.name = "Head"
bpy.ops.export_scene.gltf(filepath=dst, export_format="GLB", export_morph=True, export_morph_normal=False,
                          export_apply=False, export_yup=True)
print("remeshed: %d vertices, %d faces, %d shape keys" % (len(new.data.vertices), len(new.data.polygons),
                                                        len(keys) - len(dropped)))
