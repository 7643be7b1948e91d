"""Read the scene's lights, ambient light, attenuation and camera into the core's :class:`Lighting`."""

from __future__ import annotations

from dataclasses import dataclass

from ..shading.illumination import Light, Lighting, Viewer
from .scene import world_matrix


@dataclass
class SceneLighting:
    """The scene's lights and camera, before a mesh's materials are added."""

    lighting: Lighting
    warnings: list[str]


def read_lighting(scene, view_layer, depsgraph) -> SceneLighting:
    """Lights (visible light objects of the view layer), ambient, attenuation, camera."""
    settings = scene.shading_models
    warnings: list[str] = []
    lights: list[Light] = []
    area_lights: list[str] = []
    for obj in view_layer.objects:
        if obj.type != "LIGHT" or not obj.visible_get(view_layer=view_layer):
            continue
        data = obj.data
        matrix = world_matrix(obj.evaluated_get(depsgraph))
        color = tuple(float(c) * data.shading_models.intensity for c in data.color)
        kind = data.type if data.type in ("POINT", "SUN", "SPOT", "AREA") else "POINT"
        if kind == "AREA":
            area_lights.append(obj.name)
        spot = {"spot_size": data.spot_size, "spot_blend": data.spot_blend} if kind == "SPOT" else {}
        lights.append(
            Light(kind=kind, color=color, position=tuple(matrix[:3, 3]), axis=tuple(matrix[:3, 2]), **spot)
        )
    if area_lights:
        warnings.append(f"Area light{'s' if len(area_lights) > 1 else ''} {', '.join(area_lights)} treated as point lights")
    if not lights:
        warnings.append("No visible lights in the view layer: ambient light only")
    viewer = None
    camera = scene.camera
    if camera is not None:
        matrix = world_matrix(camera.evaluated_get(depsgraph))
        if camera.type == "CAMERA" and camera.data.type == "ORTHO":
            viewer = Viewer(direction=tuple(matrix[:3, 2]))
        else:
            viewer = Viewer(position=tuple(matrix[:3, 3]))
    ambient = tuple(float(c) * settings.ambient_intensity for c in settings.ambient_color)
    lighting = Lighting(lights=tuple(lights), ambient=ambient, attenuation=tuple(settings.attenuation), viewer=viewer)
    return SceneLighting(lighting, warnings)
