"""The test scene, built in Blender's Python: a cube on a plane, a sun, a camera, Principled materials
(a red rough dielectric cube, a grey plane), a uniform blue-grey world, 80 x 60 at 50 % (a 40 x 30 film). It starts from factory settings, which
disables add-ons: enable the add-on after build()."""
import math

import bpy


def principled(name, color, roughness=0.6, metallic=0.0):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    bsdf = m.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Metallic"].default_value = metallic
    return m


def build(world_strength=0.3, reset=True):
    """reset: start from empty factory settings (background mode); else (the UI, whose screens a
    settings reload would replace) remove what the startup file holds."""
    if reset:
        bpy.ops.wm.read_factory_settings(use_empty=True)
    else:
        for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.lights, bpy.data.cameras,
                           bpy.data.materials):
            for block in list(collection):
                collection.remove(block)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 80, 60, 50
    bpy.ops.mesh.primitive_plane_add(size=8.0)
    plane = bpy.context.active_object
    plane.name = "Floor"
    plane.data.materials.append(principled("Grey", (0.5, 0.5, 0.5), roughness=1.0))
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0, 0, 0.5), rotation=(0, 0, math.radians(30)))
    cube = bpy.context.active_object
    cube.name = "Cube"
    cube.modifiers.new("Bevel", "BEVEL").width = 0.1  # applied by the export
    cube.data.materials.append(principled("Red", (0.8, 0.1, 0.05), roughness=0.5))
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (math.radians(40), 0, math.radians(30))
    scene.collection.objects.link(sun)
    # A camera that is not the active one, made first: the add-on must pick the active camera.
    other = bpy.data.objects.new("Another camera", bpy.data.cameras.new("Another camera"))
    other.location = (0, 0, 10)
    scene.collection.objects.link(other)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location = (4.0, -4.0, 3.0)
    cam.rotation_euler = (math.radians(63), 0, math.radians(45))
    scene.collection.objects.link(cam)
    scene.camera = cam
    world = bpy.data.worlds.new("World")
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (0.4, 0.5, 0.6, 1.0)
    bg.inputs["Strength"].default_value = world_strength
    scene.world = world
    return scene
