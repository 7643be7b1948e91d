"""The bake in glTF: Blender's exporter, with its defaults, writes a valid file.

glTF holds vertex colours (``COLOR_n``) in [0, 1], and Khronos' validator rejects a float
value outside it (``ACCESSOR_NON_CLAMPED``). Blender's exporter copies a FLOAT_COLOR
attribute as it is, so a default bake (FLOAT_COLOR, unclamped) whose highlights pass 1
made an invalid file (measured: one error per value above 1). The exporter calls the
hooks of every enabled add-on whose module has a ``glTF2ExportUserExtension`` class
(``io_scene_gltf2``: ``export_user_extensions``, on 4.5 and 5.x); the add-on's top-level
module exposes :class:`glTF2ExportUserExtension` below, whose ``gather_mesh_hook`` clamps
every float ``COLOR_n`` accessor to [0, 1] after the exporter gathered the mesh. So
``COLOR_0`` is the bake clamped to [0, 1], what the screen shows of it under Blender's
Standard view transform (``tests/integration/test_gltf.py``). Normalised integer colours
(BYTE_COLOR, or the exporter's 16-bit ``COLOR_1``…) are in range already.
"""

from __future__ import annotations

import numpy as np

FLOAT = 5126  # glTF's componentType for float32


def clamp_colours(mesh) -> tuple[int, int]:
    """Clamp each float ``COLOR_n`` accessor of a glTF ``mesh`` (the exporter's objects) to
    [0, 1] in place; returns (values changed, values)."""
    changed = total = 0
    for primitive in mesh.primitives or ():
        for name, accessor in (primitive.attributes or {}).items():
            data = getattr(accessor, "buffer_view", None)
            if not name.startswith("COLOR_") or int(accessor.component_type) != FLOAT or not hasattr(data, "data"):
                continue
            values = np.frombuffer(data.data, np.float32)
            clamped = np.clip(values, 0.0, 1.0)
            outside = int(np.count_nonzero(clamped != values))
            changed, total = changed + outside, total + values.size
            if outside:
                data.data = clamped.astype(np.float32).tobytes()
                for bound in ("max", "min"):
                    if getattr(accessor, bound, None) is not None:
                        setattr(accessor, bound, [min(max(float(v), 0.0), 1.0) for v in getattr(accessor, bound)])
    return changed, total


class glTF2ExportUserExtension:  # noqa: N801 (the exporter looks for this name)
    """The glTF exporter's hooks (see the module doc)."""

    def gather_mesh_hook(self, gltf2_mesh, blender_mesh, blender_object, vertex_groups, modifiers, materials,
                         export_settings) -> None:
        changed, total = clamp_colours(gltf2_mesh)
        if changed:
            export_settings["log"].info(
                f"Shading Models: {changed:,} of {total:,} vertex colour values of '{blender_mesh.name}' were outside "
                "0–1, glTF's range: clamped to it"
            )


def values_above_one(colors: list[np.ndarray]) -> tuple[int, int, float]:
    """(values above 1, values, the largest) over (N, 3) RGB arrays, for the bake's report."""
    above = sum(int(np.count_nonzero(c > 1.0)) for c in colors)
    total = sum(c.size for c in colors)
    top = max((float(c.max()) for c in colors if c.size), default=0.0)
    return above, total, top
