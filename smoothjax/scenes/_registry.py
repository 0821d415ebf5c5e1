"""The 21 benchmark scenes (7 shaders x 3 parallax mappings on the plane) by name."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax.numpy as jnp

from ._camera import plane
from ._parallax import PARALLAX_KINDS, apply_parallax
from ._shaders import SHADERS

#: The seven base shaders, in the paper's order.
SHADER_NAMES: tuple[str, ...] = tuple(SHADERS)

SceneFn = Callable[[Any, Any, Any], tuple[Any, Any, Any]]


@dataclasses.dataclass(frozen=True)
class Scene:
    """One benchmark scene: a shader on the plane with a parallax mapping.

    - `name`: the registry name (`"bricks"`, `"bricks_bumps"`, `"bricks_ripples"`, ...).
    - `shader`, `parallax`: its parts; `geometry`: `"plane"`.
    - `fn`: the scene, `fn(x, y, t) -> (r, g, b)`: float pixel coordinates (x = 0..W-1 left to
      right, y = 0..H-1 top to bottom, no half-pixel offset) and time, any shapes that broadcast;
      returns three arrays of the broadcast shape (grey scenes return the same array three times).
      Plain elementwise JAX: it works under jit, vmap and the smoothing transform.
    - `is_grey`: a grey shader (its error counts one channel in the original's sample error).
    - `animated`: whether the image changes with t (through the shader or the ripples; the camera
      yaw t turns every scene's view).
    - `width`, `height`: the image size the camera is set up for.

    !!! Example
        ```python
        scene = get_scene("checkerboard")
        scene.is_grey, scene.animated  # True, False
        r, g, b = scene(jnp.float32(240.0), jnp.float32(300.0))
        ```
    """

    name: str
    shader: str
    parallax: str
    fn: SceneFn = dataclasses.field(repr=False, compare=False)
    is_grey: bool
    animated: bool
    width: int = 480
    height: int = 320
    geometry: str = "plane"

    def __call__(self, x: Any, y: Any, t: Any = 0.0) -> tuple[Any, Any, Any]:
        return self.fn(x, y, t)


def scene_name(shader: str, parallax: str = "none") -> str:
    """The registry name of a shader with a parallax mapping (`"bricks"`, `"bricks_bumps"`).

    !!! Example
        ```python
        scene_name("fire", "ripples")  # "fire_ripples"
        ```
    """
    return shader if parallax == "none" else f"{shader}_{parallax}"


def list_scenes() -> list[str]:
    """The names of the 21 benchmark scenes, shader-major (`bricks`, `bricks_bumps`,
    `bricks_ripples`, `checkerboard`, ...).

    !!! Example
        ```python
        len(list_scenes())  # 21
        ```
    """
    return [scene_name(s, p) for s in SHADER_NAMES for p in PARALLAX_KINDS]


def _float_dtype(*args: Any) -> Any:
    dts = [jnp.asarray(a).dtype for a in args if hasattr(a, "dtype")]
    dts = [d for d in dts if jnp.issubdtype(d, jnp.floating)]
    return jnp.result_type(*dts) if dts else jnp.float32


def _make_fn(shader: str, parallax: str, width: int) -> SceneFn:
    shade, grey, _ = SHADERS[shader]

    def fn(x: Any, y: Any, t: Any = 0.0) -> tuple[Any, Any, Any]:
        dtype = _float_dtype(x, y, t)
        x = jnp.asarray(x, dtype)
        y = jnp.asarray(y, dtype)
        t = jnp.asarray(t, dtype)
        shape = jnp.broadcast_shapes(jnp.shape(x), jnp.shape(y), jnp.shape(t))
        surface = apply_parallax(plane(x, y, t, width), parallax, t)
        out = shade(surface)
        if grey:
            c = jnp.broadcast_to(jnp.asarray(out, dtype), shape)
            return (c, c, c)
        return tuple(  # type: ignore[return-value]
            jnp.broadcast_to(jnp.asarray(c, dtype), shape) for c in out)

    fn.__name__ = scene_name(shader, parallax)
    fn.__qualname__ = fn.__name__
    return fn


def get_scene(name: str, parallax: str | None = None, *, width: int = 480,
              height: int = 320) -> Scene:
    """Look a scene up by name.

    **Arguments:**

    - `name`: a base shader (`"bricks"`, `"checkerboard"`, `"circles"`, `"color_circles"`,
      `"fire"`, `"sin_quadratic"`, `"zigzag"`) or a full registry name such as `"fire_ripples"`.
    - `parallax`: `"none"`, `"bumps"` or `"ripples"` (default: the one in `name`, else `"none"`).
    - `width`, `height`: the image size (the camera's field of view is set by the width).

    **Returns:** a `Scene`.

    !!! Example
        ```python
        scene = get_scene("bricks", parallax="bumps")
        r, g, b = scene.fn(jnp.float32(240.0), jnp.float32(300.0), 0.0)
        ```
    """
    shader = name
    in_name = None
    for kind in PARALLAX_KINDS[1:]:
        if name.endswith("_" + kind) and name[: -len(kind) - 1] in SHADERS:
            shader, in_name = name[: -len(kind) - 1], kind
    if shader not in SHADERS:
        raise KeyError(f"unknown scene {name!r}; the scenes are {list_scenes()}")
    if parallax is None:
        parallax = in_name or "none"
    elif in_name is not None and parallax != in_name:
        raise ValueError(f"scene {name!r} already names parallax {in_name!r}, not {parallax!r}")
    if parallax not in PARALLAX_KINDS:
        raise ValueError(f"unknown parallax {parallax!r}; expected one of {PARALLAX_KINDS}")
    if width <= 0 or height <= 0:
        raise ValueError(f"the image size must be positive, got {width} x {height}")
    _, grey, animated = SHADERS[shader]
    return Scene(
        name=scene_name(shader, parallax),
        shader=shader,
        parallax=parallax,
        fn=_make_fn(shader, parallax, width),
        is_grey=grey,
        animated=animated or parallax == "ripples",
        width=width,
        height=height,
    )


__all__ = ["SHADER_NAMES", "Scene", "get_scene", "list_scenes", "scene_name"]
