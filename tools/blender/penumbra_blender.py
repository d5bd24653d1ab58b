"""Penumbra's bridge to Blender (tested with Debian's Blender 3.4, headless).

Import a lit mesh with its float radiance driving an emission shader, so that
Blender shows the light as Penumbra solved it; export Blender's active camera
as a Penumbra camera JSON.

    blender -b --python tools/blender/penumbra_blender.py -- import LIT.ply|LIT.glb \
        [--camera CAM.json] [--unit mm] [--up y|z] [--exposure E] \
        [--render OUT.png --width W --height H --samples N] [--save OUT.blend]
    blender -b SCENE.blend --python tools/blender/penumbra_blender.py -- export-camera CAM.json \
        [--unit mm] [--up y|z]

Axes and units: Blender is +Z up, in metres. A PLY is in the scene's own
units and axes: --unit (m, cm, mm, km, in, ft; default: millimetres when the
mesh is more than 100 units across, else metres, as `penumbra mesh` guesses
for glTF) and --up (default y). A glTF is in metres, +Y up, and says which
unit and axis its scene had (asset.extras), so --unit and --up are not needed.
A scene's +Y up turns to Blender's +Z up by +90 degrees about X:
(x, y, z) -> (x, -z, y).

Colour: the shader emits radiance B / pi times the exposure (--exposure,
default the one the file records), and the scene uses the Standard view
transform, so a Cycles render is the sRGB image `penumbra render --exposure E`
writes of the same mesh and camera.
"""

import argparse
import json
import math
import re
import struct
import sys

import bpy
from mathutils import Matrix, Vector

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "km": 1000.0, "in": 0.0254, "ft": 0.3048}


# ------------------------------------------------------------------ reading


def read_ply(path):
    """(positions, radiosity, triangles, exposure) of a PLY written by
    `penumbra mesh` (binary little-endian or ASCII, any numeric types)."""
    data = open(path, "rb").read()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply") or end < 0:
        raise SystemExit(f"{path}: not a PLY file")
    header = data[:end].decode("latin-1").splitlines()
    body = data[end + len(b"end_header\n"):]
    fmt = next(l.split()[1] for l in header if l.startswith("format"))
    exposure = 1.0
    for l in header:
        m = re.match(r"comment exposure ([0-9.eE+-]+)", l)
        if m:
            exposure = float(m.group(1))
    elements, current = [], None
    for l in header:
        w = l.split()
        if w and w[0] == "element":
            current = {"name": w[1], "count": int(w[2]), "props": []}
            elements.append(current)
        elif w and w[0] == "property":
            current["props"].append((w[-1], w[1:-1]))
    codes = {"char": "b", "uchar": "B", "short": "h", "ushort": "H", "int": "i", "uint": "I",
             "float": "f", "double": "d", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
             "int32": "i", "uint32": "I", "float32": "f", "float64": "d"}
    order = "<" if fmt != "binary_big_endian" else ">"
    tokens = body.split() if fmt == "ascii" else None
    pos, at = 0, 0

    def scalar(kind):
        nonlocal pos, at
        if tokens is not None:
            at += 1
            return float(tokens[at - 1])
        code = order + codes[kind]
        (v,) = struct.unpack_from(code, body, pos)
        pos += struct.calcsize(code)
        return v

    rows = {}
    for e in elements:
        rows[e["name"]] = []
        for _ in range(e["count"]):
            row = {}
            for name, kind in e["props"]:
                if kind[0] == "list":
                    n = int(scalar(kind[1]))
                    row[name] = [int(scalar(kind[2])) for _ in range(n)]
                else:
                    row[name] = scalar(kind[0])
            rows[e["name"]].append(row)
    verts = rows.get("vertex", [])
    positions = [(v["x"], v["y"], v["z"]) for v in verts]
    if verts and "radiosity_r" in verts[0]:
        radiosity = [(v["radiosity_r"], v["radiosity_g"], v["radiosity_b"]) for v in verts]
    else:
        def lin(c):
            c /= 255.0
            return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4
        radiosity = [tuple(math.pi * lin(v[k]) for k in ("red", "green", "blue")) for v in verts]
    triangles = [tuple(f["vertex_indices"]) for f in rows.get("face", [])]
    return positions, radiosity, triangles, exposure


def read_glb(path):
    """(positions in glTF metres, radiosity, triangles, exposure, extras) of a
    binary glTF written by `penumbra mesh -o LIT.glb`."""
    data = open(path, "rb").read()
    if data[:4] != b"glTF":
        raise SystemExit(f"{path}: not a binary glTF (.glb)")
    n = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + n])
    bin_ = data[20 + n + 8:]

    def accessor(i, width):
        a = doc["accessors"][i]
        v = doc["bufferViews"][a["bufferView"]]
        code = {5126: "f", 5125: "I"}[a["componentType"]]
        start = v.get("byteOffset", 0) + a.get("byteOffset", 0)
        flat = struct.unpack_from("<%d%s" % (a["count"] * width, code), bin_, start)
        return [flat[k:k + width] for k in range(0, len(flat), width)]

    prim = doc["meshes"][0]["primitives"][0]
    t = doc["nodes"][0].get("translation", [0, 0, 0])
    positions = [(p[0] + t[0], p[1] + t[1], p[2] + t[2]) for p in accessor(prim["attributes"]["POSITION"], 3)]
    radiosity = accessor(prim["attributes"]["_RADIOSITY"], 3)
    flat = [i[0] for i in accessor(prim["indices"], 1)]
    triangles = [tuple(flat[k:k + 3]) for k in range(0, len(flat), 3)]
    extras = doc.get("asset", {}).get("extras", {})
    return positions, radiosity, triangles, extras.get("exposure", 1.0), extras


# ------------------------------------------------------------------ axes


def scene_to_blender(metres, z_up):
    """The matrix taking scene coordinates (metres_per_unit, +Y or +Z up) to Blender's."""
    rotate = Matrix.Identity(4) if z_up else Matrix.Rotation(math.pi / 2, 4, "X")
    return rotate @ Matrix.Scale(metres, 4)


def guess_unit(positions):
    lo = [min(p[k] for p in positions) for k in range(3)]
    hi = [max(p[k] for p in positions) for k in range(3)]
    size = math.dist(lo, hi)
    unit = "mm" if size > 100 else "m"
    print(f"penumbra_blender: scene units taken as {unit} (the mesh is {size * UNITS[unit]:.3g} m across); "
          "give --unit to state them", file=sys.stderr)
    return unit


# ------------------------------------------------------------------ building


def build_mesh(name, positions, radiosity, triangles, to_blender, exposure):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(to_blender @ Vector(p)) for p in positions], [], triangles)
    radiance = mesh.color_attributes.new("radiance", "FLOAT_COLOR", "POINT")
    flat = []
    for b in radiosity:
        flat.extend((b[0] / math.pi, b[1] / math.pi, b[2] / math.pi, 1.0))
    radiance.data.foreach_set("color", flat)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    obj.data.materials.append(emission_material(exposure))
    return obj


def emission_material(exposure):
    """Front faces emit radiance x exposure; backs are black, as Penumbra draws them."""
    mat = bpy.data.materials.new("penumbra radiance")
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    attr = nodes.new("ShaderNodeVertexColor")
    attr.layer_name = "radiance"
    emit = nodes.new("ShaderNodeEmission")
    emit.inputs["Strength"].default_value = exposure
    black = nodes.new("ShaderNodeEmission")
    black.inputs["Color"].default_value = (0, 0, 0, 1)
    geometry = nodes.new("ShaderNodeNewGeometry")
    mix = nodes.new("ShaderNodeMixShader")
    out = nodes.new("ShaderNodeOutputMaterial")
    links.new(attr.outputs["Color"], emit.inputs["Color"])
    links.new(geometry.outputs["Backfacing"], mix.inputs["Fac"])
    links.new(emit.outputs["Emission"], mix.inputs[1])
    links.new(black.outputs["Emission"], mix.inputs[2])
    links.new(mix.outputs["Shader"], out.inputs["Surface"])
    return mat


def add_camera(spec, to_blender):
    """A Blender camera for a Penumbra camera JSON (scene units and axes)."""
    eye = to_blender @ Vector(spec["eye"])
    look = to_blender @ Vector(spec["look_at"])
    up = (to_blender.to_3x3() @ Vector(spec["up"])).normalized()
    back = (eye - look).normalized()
    right = up.cross(back).normalized()
    cam_up = back.cross(right)
    basis = Matrix((right, cam_up, back)).transposed()
    data = bpy.data.cameras.new("penumbra camera")
    data.sensor_fit = "VERTICAL"
    data.angle_y = math.radians(spec["fov_y_deg"])
    obj = bpy.data.objects.new("penumbra camera", data)
    obj.matrix_world = Matrix.Translation(eye) @ basis.to_4x4()
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj
    scene = bpy.context.scene
    scene.render.resolution_x = int(spec.get("width", 512))
    scene.render.resolution_y = int(spec.get("height", 512))
    return obj


def setup_render(samples):
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 0  # emission seen directly: nothing to bounce
    scene.cycles.pixel_filter_type = "BOX"  # each pixel the mean over its own square, as penumbra render
    scene.cycles.filter_width = 1.0
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "8"
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0
    scene.view_settings.gamma = 1
    world = scene.world or bpy.data.worlds.new("black")
    scene.world = world
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0


# ------------------------------------------------------------------ commands


def axes_of(args, positions, extras):
    """(metres per unit, scene +Z up) for the file read."""
    if extras is not None:  # glTF: metres, +Y up; the file says what the scene had
        return 1.0, False, extras.get("metres_per_unit", 1.0), extras.get("scene_up_axis") == "+Z"
    unit = args.unit or guess_unit(positions)
    return UNITS[unit], args.up == "z", UNITS[unit], args.up == "z"


def cmd_import(args):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    extras = None
    if args.lit.lower().endswith(".glb"):
        positions, radiosity, triangles, exposure, extras = read_glb(args.lit)
    else:
        positions, radiosity, triangles, exposure = read_ply(args.lit)
    metres, z_up, scene_metres, scene_z_up = axes_of(args, positions, extras)
    exposure = args.exposure or exposure
    build_mesh("penumbra lit mesh", positions, radiosity, triangles, scene_to_blender(metres, z_up), exposure)
    setup_render(args.samples)
    if args.camera:
        spec = json.load(open(args.camera))
        if args.width:
            spec["width"] = args.width
        if args.height:
            spec["height"] = args.height
        add_camera(spec, scene_to_blender(scene_metres, scene_z_up))
    print(f"penumbra_blender: {len(positions)} vertices, {len(triangles)} triangles, exposure {exposure:g}",
          file=sys.stderr)
    if args.save:
        bpy.ops.wm.save_as_mainfile(filepath=args.save)
    if args.render:
        bpy.context.scene.render.filepath = args.render
        bpy.ops.render.render(write_still=True)


def cmd_export_camera(args):
    scene = bpy.context.scene
    cam = scene.camera
    if cam is None:
        raise SystemExit("penumbra_blender: the scene has no active camera")
    to_scene = scene_to_blender(UNITS[args.unit or "m"], args.up == "z").inverted()
    world = cam.matrix_world
    eye = to_scene @ world.translation
    forward = to_scene.to_3x3() @ (world.to_3x3() @ Vector((0, 0, -1)))
    up = (to_scene.to_3x3() @ (world.to_3x3() @ Vector((0, 1, 0)))).normalized()
    w, h = scene.render.resolution_x, scene.render.resolution_y
    data = cam.data
    fit = data.sensor_fit if data.sensor_fit != "AUTO" else ("HORIZONTAL" if w >= h else "VERTICAL")
    if fit == "VERTICAL":
        fov_y = data.angle_y if data.sensor_fit == "VERTICAL" else data.angle
    else:
        fov_x = data.angle_x if data.sensor_fit == "HORIZONTAL" else data.angle
        fov_y = 2 * math.atan(math.tan(fov_x / 2) * h / w)
    spec = {"eye": list(eye), "look_at": list(eye + forward.normalized() * max(forward.length, 1.0)),
            "up": list(up), "fov_y_deg": math.degrees(fov_y),
            "width": int(w * scene.render.resolution_percentage / 100),
            "height": int(h * scene.render.resolution_percentage / 100)}
    with open(args.out, "w") as f:
        json.dump(spec, f, indent=2)
    print(f"penumbra_blender: wrote {args.out}", file=sys.stderr)


def main(argv):
    parser = argparse.ArgumentParser(prog="penumbra_blender")
    sub = parser.add_subparsers(dest="command", required=True)
    imp = sub.add_parser("import", help="import a lit mesh (PLY or GLB) with its light as emission")
    imp.add_argument("lit")
    imp.add_argument("--camera")
    imp.add_argument("--unit", choices=sorted(UNITS))
    imp.add_argument("--up", choices=["y", "z"], default="y")
    imp.add_argument("--exposure", type=float)
    imp.add_argument("--render")
    imp.add_argument("--width", type=int)
    imp.add_argument("--height", type=int)
    imp.add_argument("--samples", type=int, default=16)
    imp.add_argument("--save")
    exp = sub.add_parser("export-camera", help="write the active camera as a Penumbra camera JSON")
    exp.add_argument("out")
    exp.add_argument("--unit", choices=sorted(UNITS))
    exp.add_argument("--up", choices=["y", "z"], default="y")
    args = parser.parse_args(argv)
    cmd_import(args) if args.command == "import" else cmd_export_camera(args)


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else [])
