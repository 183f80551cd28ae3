"""RGB frames of the simulated scene through MuJoCo's offscreen renderer.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when it is first imported: set
``MUJOCO_GL=egl`` (GPU, headless) or ``MUJOCO_GL=osmesa`` (software) before importing
collar_gym; without a display, :mod:`collar_gym.simulation` defaults it to ``egl``.
"""

from __future__ import annotations

import mujoco
import numpy as np


class RenderUnavailable(RuntimeError):
    """No OpenGL backend could create MuJoCo's offscreen context."""


_renderers: dict[tuple[int, int, int], mujoco.Renderer] = {}


def _camera(model: mujoco.MjModel) -> mujoco.MjvCamera:
    """A free camera looking at the collar and the pin tip from the side, slightly above."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (0.0, 0.0, -0.003)
    cam.distance = 0.04
    cam.azimuth = 120.0
    cam.elevation = -12.0
    return cam


def render_frame(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    width: int = 480,
    height: int = 360,
    camera: str | int = -1,
) -> np.ndarray:
    """Render the scene of ``data`` as an RGB array of shape (height, width, 3), uint8.

    :param model: the model the renderer is built on (the episode's, or one with the same
        visuals: the pose comes from ``data``).
    :param data: its current state.
    :param width: frame width in pixels (at most the model's offscreen width, 640).
    :param height: frame height in pixels (at most 480).
    :param camera: a named camera, its id, or -1 for the default side view.
    :raises ValueError: when ``width`` or ``height`` is not a whole number of pixels from 1 to
        the model's offscreen size (MuJoCo's own refusal read as a missing OpenGL backend).
    :raises RenderUnavailable: when no OpenGL backend works here.
    """
    buffer = model.vis.global_
    for name, value, most in (
        ("width", width, buffer.offwidth),
        ("height", height, buffer.offheight),
    ):
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, np.integer))
            or not 1 <= value <= most
        ):
            raise ValueError(f"{name}={value!r}: expected a whole number of pixels, 1 to {most}")
    key = (id(model), width, height)
    renderer = _renderers.get(key)
    if renderer is None:
        try:
            renderer = mujoco.Renderer(model, height, width)
        except Exception as error:  # the backends fail with many error types
            raise RenderUnavailable(
                f"MuJoCo could not open an OpenGL context ({type(error).__name__}: {error}); "
                "set MUJOCO_GL=egl or MUJOCO_GL=osmesa before importing collar_gym"
            ) from error
        for old in _renderers.values():  # one renderer at a time
            old.close()
        _renderers.clear()
        _renderers[key] = renderer
    cam = _camera(model) if camera == -1 else camera
    renderer.update_scene(data, camera=cam)
    return renderer.render().copy()
