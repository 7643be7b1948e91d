"""``diffuse_source = 'CYCLES_ALBEDO'``: Cycles bakes the albedo of any node tree, and ``Od`` is read from it.

For one object: its materials each get a temporary Image Texture node holding a
temporary float image (the node Cycles bakes into), every Principled BSDF's Specular IOR
Level is set to 0, in node groups too (nested), with any link into it muted (measured:
Cycles' DIFFUSE/COLOR pass is then the Base Color, not the Base Color darkened by the
specular layer; a Principled BSDF inside a group, or one whose Specular IOR Level a Value
node drives, left Od 2–3 % dark), and Cycles bakes ``DIFFUSE`` with
``pass_filter={'COLOR'}`` through the mesh's active render UV map, with an EXTEND margin
so that bilinear lookups near UV seams stay inside the bake. The pixels are read once; then the
nodes, the image, the Specular IOR Levels and their links, the render engine, its sample count and the
selection are put back as they were, whatever happened. The result is the core's
``Texture`` (linear float, Linear, EXTEND), sampled like any texture at each sample's UV.
"""

from __future__ import annotations

import bpy

from ..errors import BakeError
from ..shading.texture import Texture
from .images import rgb_pixels
from .node_trees import nodes_within

MARGIN = 16  # texels Cycles extends the albedo beyond the UV islands
# How: EXTEND. Blender 5.3.1's default ADJACENT_FACES margin darkens texels of a constant
# albedo on a UV sphere to 0.745 of it (measured; 4.5.17 and 5.0.1 keep it to 1e-7).
IMAGE_NAME = "Shading Models albedo (temporary)"


def bake_albedo(obj, uv_map: str, resolution: int) -> Texture:
    """Cycles' albedo of ``obj``'s materials at ``resolution``² through ``uv_map``."""
    if "cycles" not in bpy.context.preferences.addons:  # its render engine is gone with it
        raise BakeError(
            f"A material of '{obj.name}' takes its Diffuse Source from Cycles Albedo, which needs Cycles, and the "
            "Cycles Render Engine add-on is disabled: enable it (Edit → Preferences → Add-ons), or set the "
            "material's Diffuse Source to Base Color or Custom"
        )
    materials = []
    for slot in obj.material_slots:
        material = slot.material
        if material is not None and material not in materials:
            materials.append(material)
    for material in materials:
        if material.node_tree is None or (bpy.app.version < (5, 0, 0) and not material.use_nodes):
            raise BakeError(f"Cycles cannot bake the albedo of '{obj.name}': its material '{material.name}' has no nodes")
        if material.library is not None:
            raise BakeError(f"Cycles cannot bake the albedo of '{obj.name}': its material '{material.name}' is linked from a library")
    if not materials:
        raise BakeError(f"'{obj.name}' has no material whose albedo Cycles could bake")
    for bsdf in principled_nodes([material.node_tree for material in materials]):
        tree = bsdf.id_data
        if tree.library is not None:
            raise BakeError(
                f"Cycles cannot bake the albedo of '{obj.name}' without its specular layer: the node group "
                f"'{tree.name}' is linked from a library, so the Specular IOR Level of its {bsdf.name} cannot be set "
                "to 0 for the bake; make the group local (Object → Relations → Make Local → All)"
            )
    state = _State(bpy.context, obj, materials)
    image = bpy.data.images.new(IMAGE_NAME, resolution, resolution, alpha=True, float_buffer=True)
    try:
        state.prepare(image)
        result = bpy.ops.object.bake(
            type="DIFFUSE", pass_filter={"COLOR"}, target="IMAGE_TEXTURES", uv_layer=uv_map, margin=MARGIN,
            margin_type="EXTEND", use_clear=True, use_selected_to_active=False, save_mode="INTERNAL",
        )
        if result != {"FINISHED"}:
            raise BakeError(f"Cycles' albedo bake of '{obj.name}' returned {result}")
        pixels, _ = rgb_pixels(image)
    except RuntimeError as error:  # bpy.ops reports Cycles' errors as RuntimeError
        raise BakeError(f"Cycles' albedo bake of '{obj.name}' failed: {str(error).removeprefix('Error: ').strip()}") from None
    finally:
        state.restore()
        bpy.data.images.remove(image)
    return Texture(pixels, srgb=False, interpolation="Linear", extension="EXTEND", name=f"Cycles albedo of '{obj.name}'")


class _State:
    """What the albedo bake changes, and how to put it back."""

    def __init__(self, context, obj, materials):
        self.context, self.obj, self.materials = context, obj, materials
        self.scene = context.scene
        self.engine = self.scene.render.engine
        self.samples = getattr(getattr(self.scene, "cycles", None), "samples", None)
        view_layer = context.view_layer
        self.selected = [o for o in view_layer.objects if o.select_get()]
        self.active = view_layer.objects.active
        self.nodes: list[tuple[object, object, object]] = []  # (tree, node added, node active before)
        self.levels: list[tuple[object, float]] = []  # (socket, value before)
        self.muted: list[object] = []  # links into a Specular IOR Level, muted for the bake

    def prepare(self, image) -> None:
        for material in self.materials:
            tree = material.node_tree
            node = tree.nodes.new("ShaderNodeTexImage")
            node.image = image
            self.nodes.append((tree, node, tree.nodes.active))
            tree.nodes.active = node
        for bsdf in principled_nodes([material.node_tree for material in self.materials]):
            socket = bsdf.inputs["Specular IOR Level"]
            self.levels.append((socket, socket.default_value))
            socket.default_value = 0.0
            for link in socket.links:
                if not link.is_muted:
                    link.is_muted = True
                    self.muted.append(link)
        self.scene.render.engine = "CYCLES"
        if self.samples is not None:
            self.scene.cycles.samples = 1  # the colour pass is not sampled noise: one is exact
        view_layer = self.context.view_layer
        for other in self.selected:
            other.select_set(False)
        self.obj.select_set(True)
        view_layer.objects.active = self.obj

    def restore(self) -> None:
        for link in reversed(self.muted):
            link.is_muted = False
        for socket, value in reversed(self.levels):
            socket.default_value = value
        for tree, node, active in reversed(self.nodes):
            tree.nodes.remove(node)
            if active is not None:
                tree.nodes.active = active
        if self.samples is not None:
            self.scene.cycles.samples = self.samples
        self.scene.render.engine = self.engine
        view_layer = self.context.view_layer
        self.obj.select_set(False)
        for other in self.selected:
            other.select_set(True)
        view_layer.objects.active = self.active


def principled_nodes(trees: list) -> list:
    """Every Principled BSDF of ``trees`` and of the node groups they use, nested groups
    included, each group once (a group several materials share is one tree)."""
    return [node for node in nodes_within(trees) if node.type == "BSDF_PRINCIPLED"]

