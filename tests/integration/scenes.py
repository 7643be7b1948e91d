"""Scene builders and read-backs for the integration tests (real bpy, no mocks)."""

from __future__ import annotations

import math

import bpy
import numpy as np
from mathutils import Matrix, Vector


def select_only(*objects) -> None:
    bpy.context.view_layer.update()  # objects linked by bpy.data are in the view layer after a sync
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj in objects)
    bpy.context.view_layer.objects.active = objects[0] if objects else None


def uv_sphere(name="Sphere", segments=24, rings=12, location=(0, 0, 0), radius=1.0, smooth=True):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings, radius=radius, location=location)
    obj = bpy.context.object
    obj.name = name
    if smooth:
        bpy.ops.object.shade_smooth()
    return obj



def shiny_sphere():
    """A 16 × 8 sphere of a shiny material under a bright sun, seen by a camera, selected:
    its highlight passes 1 (a float bake keeps values above 1)."""
    sphere = uv_sphere(segments=16, rings=8)
    sphere.data.materials.append(material("Shiny", ka=0.3, kd=0.9, ks=0.9, shininess=8))
    sun((0.3, -0.5, 1.0), intensity=1.5)
    camera((0, -6, 2))
    bpy.ops.object.select_all(action="DESELECT")
    sphere.select_set(True)
    bpy.context.view_layer.objects.active = sphere
    return sphere

def cube(name="Cube", location=(0, 0, 0), size=2.0):
    bpy.ops.mesh.primitive_cube_add(size=size, location=location)
    obj = bpy.context.object
    obj.name = name
    return obj


def sun(direction_to_light=(0.3, -0.4, 1.0), name="Sun", color=(1, 1, 1), intensity=1.0):
    """A sun whose light arrives from ``direction_to_light`` (its +Z axis points there)."""
    data = bpy.data.lights.new(name, "SUN")
    data.color = color
    data.shading_models.intensity = intensity
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    obj.rotation_mode = "QUATERNION"
    obj.rotation_quaternion = Vector((0, 0, 1)).rotation_difference(Vector(direction_to_light).normalized())
    return obj


def point_light(location, name="Point", color=(1, 1, 1), intensity=1.0, kind="POINT"):
    data = bpy.data.lights.new(name, kind)
    data.color = color
    data.shading_models.intensity = intensity
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    bpy.context.scene.collection.objects.link(obj)
    return obj


def camera(location=(0, -6, 2), look_at=(0, 0, 0), ortho=False):
    data = bpy.data.cameras.new("Camera")
    if ortho:
        data.type = "ORTHO"
    obj = bpy.data.objects.new("Camera", data)
    obj.location = location
    direction = Vector(look_at) - Vector(location)
    obj.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj
    return obj


def material(name, **coefficients):
    """A material with the add-on's coefficients; giving ``diffuse_color`` makes it the
    material's Od (diffuse source CUSTOM), unless a ``diffuse_source`` is given too."""
    mat = bpy.data.materials.new(name)
    if "diffuse_color" in coefficients:
        coefficients.setdefault("diffuse_source", "CUSTOM")
    for key, value in coefficients.items():
        setattr(mat.shading_models, key, value)
    return mat


def diffuse_colour(mat) -> Vector:
    """The spec's Od of a material without textures, read plainly: the Custom colour, or
    the Principled BSDF's Base Color value (the viewport colour when there are no nodes)."""
    if mat is None:
        return Vector((0.8, 0.8, 0.8))
    if mat.shading_models.diffuse_source == "CUSTOM":
        return Vector(mat.shading_models.diffuse_color)
    uses_nodes = mat.node_tree is not None and (bpy.app.version >= (5, 0, 0) or mat.use_nodes)
    if not uses_nodes:
        return Vector(mat.diffuse_color[:3])
    principled = [n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED"]
    assert len(principled) == 1 and not principled[0].inputs["Base Color"].is_linked, "one plain Principled BSDF"
    return Vector(principled[0].inputs["Base Color"].default_value[:3])


def cycles_white(obj):
    """ka = ks = 0, kd = 1, white for the add-on and a white Principled BSDF for Cycles."""
    white = material("White", ka=0.0, kd=1.0, ks=0.0, diffuse_color=(1, 1, 1))
    if white.node_tree is None:  # Blender 4.5 makes new materials without nodes
        white.use_nodes = True
    principled = next(n for n in white.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    principled.inputs["Base Color"].default_value = (1, 1, 1, 1)
    obj.data.materials.append(white)
    return white


def update():
    bpy.context.view_layer.update()


def colors(mesh, name, prop="color") -> np.ndarray:
    attribute = mesh.color_attributes[name]
    buffer = np.empty(len(attribute.data) * 4, np.float32)
    attribute.data.foreach_get(prop, buffer)
    return buffer.reshape(-1, 4)


def attribute_snapshot(mesh) -> dict:
    """Every attribute's name, domain, type and raw bytes, to prove what a bake did not touch."""
    snapshot = {}
    for attribute in mesh.attributes:
        if attribute.data_type in ("FLOAT_COLOR", "BYTE_COLOR"):
            prop, width, dtype = "color", 4, np.float32
        elif attribute.data_type in ("FLOAT_VECTOR",):
            prop, width, dtype = "vector", 3, np.float32
        elif attribute.data_type == "FLOAT2":
            prop, width, dtype = "vector", 2, np.float32
        elif attribute.data_type in ("INT", "BOOLEAN", "FLOAT", "INT8"):
            prop, width, dtype = "value", 1, {"FLOAT": np.float32, "BOOLEAN": bool}.get(attribute.data_type, np.int32)
        elif attribute.data_type == "INT32_2D":
            prop, width, dtype = "value", 2, np.int32
        else:
            continue
        buffer = np.empty(len(attribute.data) * width, dtype)
        attribute.data.foreach_get(prop, buffer)
        snapshot[attribute.name] = (attribute.domain, attribute.data_type, buffer.tobytes())
    return snapshot


# --- An independent evaluation of the spec, one sample at a time with mathutils -------------


def spot_factor(cosine: float, spot_size: float, spot_blend: float) -> float:
    """The spec's S (docs/theory.md), written out: 0 outside the cone, smoothstep over the band.

    ``cosine``: cos of the angle between the spot's axis (its −Z) and the direction from the
    light to the point; the cone's edge is at ``cos(spot_size/2)``, the band is
    ``(1 − edge)·spot_blend`` wide inside it.
    """
    edge = math.cos(spot_size / 2)
    width = (1 - edge) * spot_blend
    if cosine <= edge:
        return 0.0
    if width <= 0:
        return 1.0
    t = min(1.0, (cosine - edge) / width)
    return t * t * (3 - 2 * t)


def attenuation(d: float, c0: float, c1: float, c2: float) -> float:
    """The spec's f_att(d) = min(1, 1/(c0 + c1·d + c2·d²)); a denominator <= 0 is no attenuation."""
    denominator = c0 + c1 * d + c2 * d * d
    return min(1.0, 1.0 / denominator) if denominator > 0 else 1.0


def transform_world(obj) -> Matrix:
    """An object's world matrix from its own transform and its parents' (no constraints).

    Not ``matrix_world``: for an object Blender has not evaluated (hidden with the monitor
    icon) that is stale, the identity for one never shown.
    """
    local = Matrix.LocRotScale(obj.location, obj.rotation_euler if obj.rotation_mode != "QUATERNION"
                               else obj.rotation_quaternion, obj.scale)
    if obj.parent is None:
        return local
    return transform_world(obj.parent) @ obj.matrix_parent_inverse @ local


def _layer_paths(layer, path=()):
    """(layer collection, collections from the scene's down to it) for every non-excluded one."""
    if layer.exclude:
        return
    path = path + (layer.collection,)
    yield layer, path
    for child in layer.children:
        yield from _layer_paths(child, path)


def _render_objects(collection):
    """Objects of a collection and of its children, where no collection on the way is disabled for render."""
    if collection.hide_render:
        return []
    objects = list(collection.objects)
    for child in collection.children:
        objects += [obj for obj in _render_objects(child) if obj not in objects]
    return objects


def _seen_by_surfaces(light) -> bool:
    """Cycles' ray visibility: a light with both Diffuse and Glossy off lights no surface."""
    return light.visible_diffuse or light.visible_glossy


def _instanced_lights(collection, instancer_world: Matrix, label: str, depth=0):
    """Lights a render finds in a collection instanced by an object at ``instancer_world``.

    Each object of the collection lands at ``instancer_world · T(−instance_offset) · its own matrix``.
    """
    if depth > 8:
        return
    placement = instancer_world @ Matrix.Translation(-Vector(collection.instance_offset))
    for obj in _render_objects(collection):
        if obj.hide_render:
            continue
        world = placement @ transform_world(obj)
        if obj.type == "LIGHT":
            if _seen_by_surfaces(obj):
                yield obj, world, f"{label} › {obj.name}"
        elif obj.instance_type == "COLLECTION" and obj.instance_collection is not None:
            yield from _instanced_lights(obj.instance_collection, world, f"{label} › {obj.name}", depth + 1)


def counted_lights(scene, view_layer=None):
    """The lights the spec counts, as (object, world matrix, label): its words, followed literally.

    "Every light of the evaluated scene that is enabled for render, lights inside collection
    instances included; a light disabled for render, in a collection disabled for render or
    excluded from the view layer does not count; hiding in the viewport does not remove it."
    And Cycles' ray visibility: a light with Diffuse and Glossy both off lights nothing.
    Viewport flags (``hide_viewport``, ``hide_get``) are never looked at here.
    """
    view_layer = view_layer or bpy.context.view_layer
    found, seen = [], set()
    for _layer, path in _layer_paths(view_layer.layer_collection):
        if any(collection.hide_render for collection in path):
            continue
        for obj in path[-1].objects:
            if obj.name_full in seen or obj.hide_render:
                continue
            seen.add(obj.name_full)
            if obj.type == "LIGHT":
                if _seen_by_surfaces(obj):
                    found.append((obj, transform_world(obj), obj.name))
            elif obj.instance_type == "COLLECTION" and obj.instance_collection is not None:
                found.extend(_instanced_lights(obj.instance_collection, transform_world(obj), obj.name))
    return found


def world_lights(scene, lights=None):
    """(kind, position, +Z axis, Il, light data) of each counted light, or of ``lights``
    given as (object, world matrix) pairs."""
    if lights is None:
        lights = [(obj, matrix) for obj, matrix, _ in counted_lights(scene)]
    result = []
    for obj, matrix in lights:
        color = Vector(obj.data.color) * obj.data.shading_models.intensity
        result.append((obj.data.type, matrix.translation.copy(), matrix.col[2].xyz.normalized(), color, obj.data))
    return result


def reference_color(scene, mat, point: Vector, normal: Vector, lights=None) -> Vector:
    """The spec's equation for one point, written out plainly (no add-on code).

    ``lights``: (object, world matrix) pairs to light with instead of :func:`counted_lights`.
    """
    s = mat.shading_models if mat is not None else None
    ka, kd, ks = (s.ka, s.kd, s.ks) if s else (0.2, 0.8, 0.5)
    n_exp = s.shininess if s else 32.0
    od = diffuse_colour(mat)
    os_ = Vector(s.specular_color) if s else Vector((1, 1, 1))
    blinn = s is not None and s.specular_model == "BLINN"
    settings = scene.shading_models
    ia = Vector(settings.ambient_color) * settings.ambient_intensity
    c = tuple(settings.attenuation)
    result = Vector((ka * od.x * ia.x, ka * od.y * ia.y, ka * od.z * ia.z))
    cam = scene.camera
    for kind, position, axis, color, data in world_lights(scene, lights):
        if kind == "SUN":
            to_light, f = axis, 1.0
        else:  # point, spot, and area (a point at its centre)
            to_light = position - point
            d = to_light.length
            to_light.normalize()
            f = attenuation(d, *c)
            if kind == "SPOT":
                f *= spot_factor((-to_light).dot(-axis), data.spot_size, data.spot_blend)
        n_dot_l = normal.dot(to_light)
        diffuse = kd * max(n_dot_l, 0.0)
        spec = 0.0
        if n_dot_l > 0 and ks > 0:
            if cam.data.type == "ORTHO":
                view = cam.matrix_world.col[2].xyz.normalized()
            else:
                view = (cam.matrix_world.translation - point).normalized()
            if blinn:
                cosine = normal.dot((to_light + view).normalized())
            else:
                cosine = (2 * n_dot_l * normal - to_light).dot(view)
            spec = ks * max(cosine, 0.0) ** n_exp
        for k in range(3):
            result[k] += f * color[k] * (diffuse * od[k] + spec * os_[k])
    return result


def face_average_normals(obj, weighting="UNIFORM"):
    """World-space face-averaged vertex normals, by a plain loop over the polygons."""
    mesh = obj.data
    matrix = obj.matrix_world
    normal_matrix = matrix.to_3x3().inverted().transposed()
    positions = [matrix @ v.co for v in mesh.vertices]
    sums = [Vector((0, 0, 0)) for _ in mesh.vertices]
    for poly in mesh.polygons:
        face_normal = (normal_matrix @ poly.normal).normalized()
        if poly.area == 0:
            continue
        verts = list(poly.vertices)
        for i, v in enumerate(verts):
            if weighting == "ANGLE":
                a = positions[verts[i - 1]] - positions[v]
                b = positions[verts[(i + 1) % len(verts)]] - positions[v]
                weight = a.angle(b)
            elif weighting == "AREA":
                weight = poly.area
            else:
                weight = 1.0
            sums[v] += weight * face_normal
    return [s.normalized() for s in sums], positions


# --- textures ------------------------------------------------------------------------------


def pattern(width, height, seed=0) -> np.ndarray:
    """(H, W, 4) 8-bit values (k/255), rows from the bottom: a checker with a gradient and
    noise in it, so neighbouring texels differ and no two rows are alike. Alpha 1."""
    rng = np.random.default_rng(seed)
    i, j = np.meshgrid(np.arange(width), np.arange(height))
    checker = ((i + j) % 2).astype(float)
    rgb = np.stack([0.15 + 0.7 * checker, (i + 0.5) / width, (j + 0.5) / height], -1)
    rgb = np.clip(rgb + rng.uniform(-0.1, 0.1, rgb.shape), 0, 1)
    pixels = np.ones((height, width, 4))
    pixels[..., :3] = np.round(rgb * 255) / 255
    return pixels.astype(np.float32)


def image(name, pixels, kind="PACKED", folder=None, float_buffer=False, colour_space=None):
    """An image holding ``pixels`` (H, W, 4): ``GENERATED`` (in memory only), ``PACKED``
    (generated, then packed into the .blend) or ``FILE`` (an 8-bit PNG, or an EXR when
    ``float_buffer``, in ``folder``, loaded from there)."""
    height, width = pixels.shape[:2]
    img = bpy.data.images.new(name, width, height, alpha=True, float_buffer=float_buffer)
    img.pixels.foreach_set(np.ascontiguousarray(pixels, np.float32).ravel())
    if kind == "PACKED":
        img.pack()
    elif kind == "FILE":
        path = str(folder / (name + (".exr" if float_buffer else ".png")))
        img.filepath_raw = path
        img.file_format = "OPEN_EXR" if float_buffer else "PNG"
        img.save()
        bpy.data.images.remove(img)
        img = bpy.data.images.load(path)
        img.name = name
    if colour_space is not None:
        img.colorspace_settings.name = colour_space
    return img


def textured_material(name, img, interpolation="Linear", extension="REPEAT", uv_map=None, **coefficients):
    """A material whose Principled BSDF's Base Color is an Image Texture of ``img``, read
    through a UV Map node naming ``uv_map`` (none: the Vector input is left unlinked), with
    the BSDF's Specular IOR Level at 0 (so Cycles' diffuse colour is the Base Color)."""
    mat = material(name, **coefficients)
    if mat.node_tree is None:  # Blender 4.5 makes new materials without nodes
        mat.use_nodes = True
    tree = mat.node_tree
    principled = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    principled.inputs["Specular IOR Level"].default_value = 0.0
    node = tree.nodes.new("ShaderNodeTexImage")
    node.name = "Albedo"
    node.image = img
    node.interpolation = interpolation
    node.extension = extension
    tree.links.new(node.outputs["Color"], principled.inputs["Base Color"])
    if uv_map is not None:
        uv_node = tree.nodes.new("ShaderNodeUVMap")
        uv_node.uv_map = uv_map
        tree.links.new(uv_node.outputs["UV"], node.inputs["Vector"])
    return mat


def uv_plane(name="Plane", size=2.0, cuts=1, uv_maps=None):
    """A square in the XY plane of side ``size`` (``cuts`` × ``cuts`` quads), whose UV map
    'UVMap' is its position mapped onto the unit square; ``uv_maps``: more maps, each a
    function of that UV, (L, 2) → (L, 2)."""
    n = cuts + 1
    xs = np.linspace(-size / 2, size / 2, n)
    verts = [(x, y, 0.0) for y in xs for x in xs]
    faces = [(j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i) for j in range(cuts) for i in range(cuts)]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    corner_verts = np.array([v for f in faces for v in f])
    uv = (np.array(verts)[corner_verts, :2] + size / 2) / size
    for map_name, fn in {"UVMap": lambda uv: uv, **(uv_maps or {})}.items():
        layer = mesh.uv_layers.new(name=map_name)
        layer.data.foreach_set("uv", np.asarray(fn(uv), np.float32).ravel())
    mesh.uv_layers["UVMap"].active_render = True
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def image_pixels(name) -> np.ndarray:
    """(H, W, 4) pixels of an image as Blender holds them."""
    img = bpy.data.images[name]
    buffer = np.empty(len(img.pixels), np.float32)
    img.pixels.foreach_get(buffer)
    return buffer.reshape(img.size[1], img.size[0], -1)


def srgb_decode(c):
    """IEC 61966-2-1, sRGB-encoded → linear, written out."""
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def reopen(path):
    """Save the open file to ``path`` and open it again (references to data die: fetch by name)."""
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
