"""The humanoid simulator of Sec. III-A, as dm_control composer code.

The top-level package selects headless EGL rendering (``MUJOCO_GL=egl``)
unless the caller chose a backend, before dm_control is imported.
"""

import os

GL_BACKENDS = ("egl", "osmesa", "glfw")


class GLUnavailableError(RuntimeError):
    """No OpenGL backend could render offscreen."""


def check_gl() -> None:
    """Create one offscreen context, or raise one clear error naming the MUJOCO_GL choices.  GLFW without a display
    is refused before it is tried: trying prints GLFW's warnings and a traceback of a half-made context."""
    backend = os.environ.get("MUJOCO_GL", "")
    if backend == "glfw" and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise GLUnavailableError(
            "MuJoCo cannot render with MUJOCO_GL='glfw': glfw needs a display, and neither DISPLAY nor "
            f"WAYLAND_DISPLAY is set. Set MUJOCO_GL to one of {', '.join(GL_BACKENDS)} with a working library: egl "
            "needs libEGL (Debian: libegl1 libgl1-mesa-dri), osmesa needs libOSMesa.")
    try:
        from dm_control import mujoco

        physics = mujoco.Physics.from_xml_string("<mujoco><worldbody><light/></worldbody></mujoco>")
        physics.render(8, 8)
    except Exception as error:  # the GL stack raises many unrelated types from deep inside
        reason = " ".join(str(error).split())[:160]
        raise GLUnavailableError(
            f"MuJoCo cannot render with MUJOCO_GL={backend!r} ({type(error).__name__}: {reason}). "
            f"Set MUJOCO_GL to one of {', '.join(GL_BACKENDS)} with a working library: egl needs libEGL "
            "(Debian: libegl1 libgl1-mesa-dri), osmesa needs libOSMesa, glfw needs a display."
        ) from error
