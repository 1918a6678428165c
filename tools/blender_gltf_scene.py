# blender_gltf_scene.py — a small scene made and exported as glTF by Blender (a real client of gpurt's import): floor, a gold Suzanne, a glass ball, four red cubes sharing one mesh (glTF nodes of one mesh: instances), camera, sun and point light.
# Run: blender -b --python tools/blender_gltf_scene.py -- OUT.glb   (Debian: apt-get install blender python3-numpy), then gpurt render OUT.glb
import sys
import bpy, math
bpy.ops.wm.read_factory_settings(use_empty=True)
def mat(name, color, metallic=0.0, rough=0.5, transmission=0.0):
    m = bpy.data.materials.new(name); m.use_nodes = True
    b = m.node_tree.nodes["Principled BSDF"]
    b.inputs["Base Color"].default_value = (*color, 1.0)
    b.inputs["Metallic"].default_value = metallic
    b.inputs["Roughness"].default_value = rough
    key = "Transmission Weight" if "Transmission Weight" in b.inputs else "Transmission"
    b.inputs[key].default_value = transmission
    return m
bpy.ops.mesh.primitive_plane_add(size=10)
bpy.context.object.data.materials.append(mat("floor", (0.8, 0.8, 0.75), rough=0.9))
bpy.ops.mesh.primitive_monkey_add(location=(0, 0, 1), rotation=(0, 0, math.radians(30)))
bpy.ops.object.shade_smooth()
bpy.context.object.data.materials.append(mat("gold", (0.9, 0.7, 0.3), metallic=1.0, rough=0.1))
bpy.ops.mesh.primitive_uv_sphere_add(radius=0.7, location=(2, -1, 0.7))
bpy.ops.object.shade_smooth()
bpy.context.object.data.materials.append(mat("glass", (1, 1, 1), rough=0.0, transmission=1.0))
bpy.ops.mesh.primitive_cube_add(size=1, location=(-2, 0.5, 0.5))
bpy.context.object.data.materials.append(mat("red", (0.8, 0.1, 0.1), rough=0.4))
cube = bpy.context.object
for k in range(1, 4):
    # Linked duplicates (Alt+D): objects sharing the cube's mesh export as nodes of one mesh.
    o = bpy.data.objects.new(f"cube{k}", cube.data)
    o.location = (-2.0 - 0.4 * k, 0.5 - 1.3 * k, 0.5 + 0.15 * k)
    o.rotation_euler = (0, 0, math.radians(20 * k))
    o.scale = (1.0, 1.0, 1.0 + 0.3 * k)
    bpy.context.collection.objects.link(o)
bpy.ops.object.camera_add(location=(6, -6, 4))
cam = bpy.context.object
cam.rotation_euler = (math.radians(65), 0, math.radians(45))
bpy.context.scene.camera = cam
bpy.ops.object.light_add(type='SUN', location=(0, 0, 10), rotation=(math.radians(30), math.radians(20), 0))
bpy.context.object.data.energy = 3
bpy.ops.object.light_add(type='POINT', location=(-3, -3, 4))
bpy.context.object.data.energy = 500
out = sys.argv[sys.argv.index("--") + 1] if "--" in sys.argv else "scene.glb"
bpy.ops.export_scene.gltf(filepath=out, export_format='GLB', export_lights=True, export_cameras=True)
