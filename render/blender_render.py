# fxr's headless-Blender backend: renders a batch of frames of the character
# with Cycles on the CPU, as fxr's Embree renderer would draw them. fxr embeds
# this file and runs it as
#   blender -b --factory-startup --python-exit-code 1 -P script.py -- batch.json
# batch.json names the character .glb, the image size and field of view, a
# binary file of float32 arrays, and per frame: the posed vertex positions and
# per-vertex albedo (offsets into the binary file; the lashes' cover once for
# the batch), the camera, the lights (their angular size too) and
# the output PNG (RGBA: fxr puts the background under it). Everything is in
# the character's (glTF) frame, +Y up; Blender's importer turns that into +Z
# up, so every point and direction goes through to_blender().
import json
import math
import sys

import numpy

numpy.bool = bool  # Blender 3.4's glTF importer uses np.bool, gone in numpy 1.24

import bmesh
import bpy
from mathutils import Matrix, Vector
from mathutils.kdtree import KDTree


def fail(message):
    print("fxr_error: " + message, flush=True)
    sys.exit(1)


def to_blender(v):
    return Vector((v[0], -v[2], v[1]))


batch = json.load(open(sys.argv[sys.argv.index("--") + 1]))
data = numpy.fromfile(batch["data"], dtype="<f4")
n = batch["vertices"]


def array(offset, count):
    return data[offset:offset + count]


bpy.ops.wm.read_factory_settings(use_empty=True)
try:
    bpy.ops.import_scene.gltf(filepath=batch["glb"])
except Exception as e:  # the importer's own message, on one line
    fail("Blender cannot import %s: %s" % (batch["glb"], str(e).strip().splitlines()[-1] if str(e).strip() else e))
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
if len(meshes) != 1:
    fail("%s: expected one mesh in Blender, found %d" % (batch["glb"], len(meshes)))
obj = meshes[0]
mesh = obj.data
# Blender's importer splits vertices where primitives (ICT's parts) meet: map
# each of Blender's vertices to fxr's vertex id by its neutral position.
world = obj.matrix_world.copy()
count = len(mesh.vertices)
co = numpy.empty(3 * count, dtype=numpy.float32)
mesh.vertices.foreach_get("co", co)
co = numpy.array([world @ Vector(p) for p in co.reshape(count, 3)])
neutral = array(batch["neutral"], 3 * n).reshape(n, 3)
want = numpy.stack([neutral[:, 0], -neutral[:, 2], neutral[:, 1]], axis=1)
tree = KDTree(n)
for i in range(n - 1, -1, -1):
    tree.insert(Vector(want[i]), i)
tree.balance()
fxr_id = numpy.empty(count, dtype=numpy.int64)
for v in range(count):
    _, i, d = tree.find(Vector(co[v]))
    if d > 1e-5:
        fail("%s: Blender's vertex %d is %.3g m from every fxr vertex" % (batch["glb"], v, d))
    fxr_id[v] = i

# The mesh as fxr draws it: no shape keys (fxr poses the vertices), no custom
# normals (they would not follow), smooth shading, the hidden eye helpers gone.
if mesh.shape_keys:
    obj.shape_key_clear()
obj.matrix_world = Matrix.Identity(4)
mesh.use_auto_smooth = False
if mesh.has_custom_normals:
    mesh.free_normals_split()
hidden = array(batch["hidden"], n) > 0.5
bm = bmesh.new()
bm.from_mesh(mesh)
bm.verts.ensure_lookup_table()
gone = [f for f in bm.faces if any(hidden[fxr_id[v.index]] for v in f.verts)]
bmesh.ops.delete(bm, geom=gone, context="FACES_ONLY")
bm.to_mesh(mesh)
bm.free()
mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))



def upstream_image(socket):
    # The first image texture feeding `socket`, through the importer's mix
    # and normal-map nodes.
    seen, stack = set(), [link.from_node for link in socket.links]
    while stack:
        node = stack.pop()
        if node.name in seen:
            continue
        seen.add(node.name)
        if node.type == "TEX_IMAGE" and node.image:
            return node.image
        for socket_in in node.inputs:
            stack.extend(link.from_node for link in socket_in.links)
    return None


# Each material slot's textures as the importer set them up (an imported
# head's base colour and normal maps; fxr's ICT file has none).
looks = []
for slot in mesh.materials:
    base = normal = None
    if slot and slot.use_nodes:
        for node in slot.node_tree.nodes:
            if node.type == "BSDF_PRINCIPLED":
                base = upstream_image(node.inputs["Base Color"])
                normal = upstream_image(node.inputs["Normal"])
    looks.append((base, normal))


def fxr_material(base, normal):
    # Diffuse (Lambert, as fxr's ray tracer) of the per-vertex albedo, times
    # the base colour texture, bent by the normal map, as fxr draws them.
    mat = bpy.data.materials.new("fxr")
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    attr = nodes.new("ShaderNodeAttribute")
    attr.attribute_name = "fxr_albedo"
    diffuse = nodes.new("ShaderNodeBsdfDiffuse")
    out = nodes.new("ShaderNodeOutputMaterial")
    colour = attr.outputs["Color"]
    if base:
        tex = nodes.new("ShaderNodeTexImage")
        tex.image, tex.interpolation, tex.extension = base, "Linear", "REPEAT"
        mix = nodes.new("ShaderNodeMixRGB")
        mix.blend_type = "MULTIPLY"
        mix.inputs["Fac"].default_value = 1.0
        links.new(colour, mix.inputs["Color1"])
        links.new(tex.outputs["Color"], mix.inputs["Color2"])
        colour = mix.outputs["Color"]
    if normal:
        tex = nodes.new("ShaderNodeTexImage")
        tex.image, tex.interpolation, tex.extension = normal, "Linear", "REPEAT"
        normal.colorspace_settings.name = "Non-Color"
        bend = nodes.new("ShaderNodeNormalMap")
        links.new(tex.outputs["Color"], bend.inputs["Color"])
        links.new(bend.outputs["Normal"], diffuse.inputs["Normal"])
    links.new(colour, diffuse.inputs["Color"])
    # The lashes' cover (the attribute's alpha, 1 elsewhere) blends them over
    # what lies behind, as fxr's tracer does.
    clear = nodes.new("ShaderNodeBsdfTransparent")
    blend = nodes.new("ShaderNodeMixShader")
    links.new(attr.outputs["Alpha"], blend.inputs["Fac"])
    links.new(clear.outputs["BSDF"], blend.inputs[1])
    links.new(diffuse.outputs["BSDF"], blend.inputs[2])
    links.new(blend.outputs["Shader"], out.inputs["Surface"])
    return mat


albedo = mesh.attributes.new("fxr_albedo", "FLOAT_COLOR", "POINT")
if any(base or normal for base, normal in looks):
    for i, (base, normal) in enumerate(looks):  # replaced in place: each face keeps its slot
        mesh.materials[i] = fxr_material(base, normal)
else:
    mesh.materials.clear()
    mesh.materials.append(fxr_material(None, None))

scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = batch["samples"]
scene.cycles.use_denoising = False
scene.cycles.use_adaptive_sampling = False
scene.cycles.seed = 0
# Direct light only, as fxr's ray tracer (ambient + lights + shadows).
scene.cycles.max_bounces = 0
scene.render.film_transparent = True
scene.render.resolution_x, scene.render.resolution_y = batch["width"], batch["height"]
scene.render.resolution_percentage = 100
scene.render.threads_mode = "FIXED" if batch["threads"] > 0 else "AUTO"
if batch["threads"] > 0:
    scene.render.threads = batch["threads"]
scene.render.image_settings.file_format = "PNG"
scene.render.image_settings.color_mode = "RGBA"
scene.render.image_settings.color_depth = "8"
scene.view_settings.view_transform = "Standard"  # plain sRGB, as fxr encodes
scene.view_settings.look = "None"
scene.view_settings.exposure = 0
scene.view_settings.gamma = 1

world_data = bpy.data.worlds.new("fxr")
scene.world = world_data
world_data.use_nodes = True
background = world_data.node_tree.nodes["Background"]

cam_data = bpy.data.cameras.new("fxr")
cam_data.sensor_fit = "VERTICAL"
cam_data.angle_y = math.radians(batch["fov_y_deg"])
camera = bpy.data.objects.new("fxr_camera", cam_data)
scene.collection.objects.link(camera)
scene.camera = camera
# fxr's camera frame is OpenCV's (x right, y down, z forward); Blender's
# camera looks down its -z with y up.
flip = Matrix(((1, 0, 0), (0, -1, 0), (0, 0, -1)))
axes = Matrix(((1, 0, 0), (0, 0, -1), (0, 1, 0)))  # glTF -> Blender world

cover = array(batch["cover"], n)[fxr_id].astype(numpy.float32)
suns = []
for i, frame in enumerate(batch["frames"]):
    p = array(frame["positions"], 3 * n).reshape(n, 3)[fxr_id]
    mesh.vertices.foreach_set("co", numpy.stack([p[:, 0], -p[:, 2], p[:, 1]], axis=1).ravel())
    a = array(frame["albedo"], 3 * n).reshape(n, 3)[fxr_id]
    albedo.data.foreach_set("color", numpy.concatenate([a, cover[:, None]], axis=1).ravel())
    mesh.update()

    c = frame["camera"]
    r = Matrix([c["rotation"][0:3], c["rotation"][3:6], c["rotation"][6:9]])
    camera.matrix_world = Matrix.Translation(to_blender(c["origin"])) @ (axes @ r @ flip).to_4x4()

    # Uniform ambient light of radiance `ambient`: a Lambert surface under it
    # reflects albedo x ambient, fxr's ambient term.
    background.inputs["Color"].default_value = (frame["ambient"],) * 3 + (1,)
    background.inputs["Strength"].default_value = 1
    while len(suns) < len(frame["lights"]):
        light = bpy.data.lights.new("fxr_sun%d" % len(suns), "SUN")
        o = bpy.data.objects.new(light.name, light)
        scene.collection.objects.link(o)
        suns.append(o)
    for k, o in enumerate(suns):
        if k >= len(frame["lights"]):
            o.data.energy = 0
            continue
        spec = frame["lights"][k]
        # A sun of strength pi x I lights a Lambert surface as fxr's light of
        # intensity I (albedo x I x cos); it shines along its local -z.
        o.data.energy = math.pi * spec["intensity"]
        o.data.angle = spec["angle"]  # angular diameter, as fxr's disk lights
        o.data.cycles.cast_shadow = bool(spec["shadows"])
        o.rotation_euler = Vector((0, 0, 1)).rotation_difference(to_blender(spec["direction"])).to_euler()

    scene.render.filepath = frame["out"]
    bpy.ops.render.render(write_still=True)
    print("fxr_frame %d" % i, flush=True)
