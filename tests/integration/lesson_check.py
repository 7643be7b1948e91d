"""Run in a fresh Blender by tests/integration/test_lesson.py: open the classroom scene that
``make lesson`` wrote and compare every bake in it with a fresh bake of the same object.

    python lesson_check.py LESSON.blend   → one line of JSON on stdout, after "RESULT "

For each model sphere: the largest difference between its saved image and a fresh image
bake with its model; for the Live sphere: the same for its colour attribute 'Live', then
Live turned on (as a script does in background mode), ks changed, one re-bake, and the
attribute against a fresh bake at the new ks.
"""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
import blender_env  # noqa: E402

bpy = blender_env.start_or_exit("lesson_check")
import numpy as np  # noqa: E402

MODELS = {"Flat": "FLAT", "Gouraud": "GOURAUD", "Phong": "PHONG", "Fast Phong": "FAST_PHONG"}


def select_only(obj) -> None:
    for other in bpy.context.view_layer.objects:
        other.select_set(other == obj)
    bpy.context.view_layer.objects.active = obj


def pixels(name: str) -> np.ndarray:
    image = bpy.data.images[name]
    values = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(values)
    return values


def colours(obj, name: str) -> np.ndarray:
    attribute = obj.data.color_attributes[name]
    values = np.empty(len(attribute.data) * 4, np.float32)
    attribute.data.foreach_get("color", values)
    return values


def fresh_attribute(obj, name: str) -> np.ndarray:
    select_only(obj)
    assert bpy.ops.shading_models.bake(model="GOURAUD", name=name, color_type="FLOAT_COLOR") == {"FINISHED"}
    return colours(obj, name)


def main(path: str) -> dict:
    bpy.ops.wm.open_mainfile(filepath=path)
    result = {"images": {}, "selected": sorted(o.name for o in bpy.context.selected_objects)}
    for name, model in MODELS.items():
        obj = bpy.data.objects[name]
        saved = pixels(f"Lesson {name}")
        select_only(obj)
        alone = {"fast_phong_tolerance": 1e6} if model == "FAST_PHONG" else {}  # as tools/lesson.py bakes it
        done = bpy.ops.shading_models.bake(model=model, target="IMAGE", resolution=512, margin=4, float_image=True,
                                           name=f"Fresh {name}", **alone)
        result["images"][name] = {"done": sorted(done), "difference": float(np.abs(saved - pixels(f"Fresh {name}")).max()),
                                  "covered": int((saved[3::4] > 0).sum())}
    result["fast_phong_against_phong"] = float(np.abs(pixels("Lesson Fast Phong") - pixels("Lesson Phong")).max())
    live = bpy.data.objects["Live"]
    settings = bpy.context.scene.shading_models
    result["sidebar"] = [settings.model, settings.attribute_name, settings.target]
    material = live.data.materials[0]
    result["material"] = [material.name, material.shading_models.ka, material.shading_models.kd,
                          material.shading_models.ks, material.shading_models.shininess]
    saved = colours(live, "Live")
    result["live_saved"] = float(np.abs(saved - fresh_attribute(live, "Fresh Live")).max())
    select_only(live)
    result["live_on"] = sorted(bpy.ops.shading_models.live(action="ON", in_background=True))
    material.shading_models.ks = 0.8
    result["live_update"] = sorted(bpy.ops.shading_models.live(action="UPDATE"))
    rebaked = colours(live, "Live")
    bpy.ops.shading_models.live(action="OFF")
    result["live_changed"] = float(np.abs(rebaked - saved).max())
    result["live_rebaked"] = float(np.abs(rebaked - fresh_attribute(live, "Fresh Live at ks 0.8")).max())
    return result


if __name__ == "__main__":
    print("RESULT " + json.dumps(main(sys.argv[1])), flush=True)
    blender_env.leave(0)
