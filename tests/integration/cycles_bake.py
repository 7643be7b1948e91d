"""Cycles set up as the cross-checks bake with it, and their figures printed (a helper module
the tests share; named so as not to shadow Blender's own ``cycles`` add-on)."""

import bpy
import numpy as np

import scenes


def cycles_scene():
    sun = scenes.sun((0.3, -0.5, 0.8))
    sun.data.energy = 1.0
    sun.data.angle = 0.0
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.render.bake.margin = 0


def report(what, difference):
    print(f"\n{what}: {difference.size} samples, median {np.median(difference):.1e}, "
          f"99th percentile {np.percentile(difference, 99):.1e}, max {difference.max():.1e}")
