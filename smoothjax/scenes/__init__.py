"""The paper's 21 benchmark scenes: 7 procedural shaders x 3 parallax mappings on the plane.

A scene is one plain JAX function `fn(x, y, t) -> (r, g, b)` of pixel coordinates and time
(camera, parallax mapping and shading inside it), elementwise, tracing only to primitives the
smoothing transform supports; the bricks' Gabor noise is a single `custom_smooth` node with the
filtered-Gabor rule.

!!! Example
    ```python
    from smoothjax.scenes import get_scene, list_scenes
    scene = get_scene("fire_ripples")
    r, g, b = scene.fn(x, y, 0.0)
    ```
"""

from ._camera import LIGHT, Geometry, plane
from ._gabor import (
    filtered_gabor,
    gabor_noise,
    gabor_plain,
    gabor_reference,
    make_gabor_noise,
)
from ._parallax import PARALLAX_KINDS, Surface, apply_parallax, height_field
from ._registry import SHADER_NAMES, Scene, get_scene, list_scenes, scene_name
from ._shaders import SHADERS

__all__ = [
    "LIGHT",
    "PARALLAX_KINDS",
    "SHADERS",
    "SHADER_NAMES",
    "Geometry",
    "Scene",
    "Surface",
    "apply_parallax",
    "filtered_gabor",
    "gabor_noise",
    "gabor_plain",
    "gabor_reference",
    "get_scene",
    "height_field",
    "list_scenes",
    "make_gabor_noise",
    "plane",
    "scene_name",
]
