"""Choose MuJoCo's OpenGL backend before MuJoCo is imported, and check that off-screen rendering works.

MuJoCo binds its GL backend once, when `mujoco` is first imported, from the `MUJOCO_GL` environment
variable (PyOpenGL does the same with `PYOPENGL_PLATFORM`). So the command line calls
`select_backend()` first thing, before anything imports `mujoco` or `dm_control`, and
`check_rendering()` before it starts a run that will write a video.

On a machine without a GPU or a display, EGL (Mesa's llvmpipe) renders on the CPU; OSMesa is the
fallback when EGL is missing and `libosmesa6` is installed.
"""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys
import warnings

from swarm_mj.errors import InputError

#: Backends MuJoCo accepts on Linux, and the PyOpenGL platform each needs (None: leave unset).
BACKENDS: dict[str, str | None] = {"egl": "egl", "osmesa": "osmesa", "glfw": None, "glx": "glx"}
DEFAULT_BACKEND = "egl"

HOW_TO_FIX = (
    "install EGL (apt-get install libegl1 libgl1-mesa-dri) or OSMesa (apt-get install libosmesa6) and "
    "set MUJOCO_GL=egl or MUJOCO_GL=osmesa; or run with --no-video"
)

# What select_backend() decided; check_rendering() uses it to decide whether a fallback is allowed.
_forced: bool = False

# The probe, run in a fresh interpreter so the backend under test binds there, not here.
_PROBE = "import sys; from swarm_mj.video.gl import _probe_in_process; e = _probe_in_process(); sys.exit(e)"


def _normalise(value: str) -> str:
    return value.strip().lower()


def _bound_backend() -> str | None:
    """The backend MuJoCo already bound in this process, or None if MuJoCo is not imported yet."""
    if "mujoco" not in sys.modules:
        return None
    module = sys.modules.get("mujoco.rendering.classic.gl_context")
    return getattr(module, "_MUJOCO_GL", os.environ.get("MUJOCO_GL", ""))


def _invalid(value: str, origin: str) -> InputError:
    return InputError(
        f"off-screen rendering is impossible: {origin} {value!r} is not a MuJoCo GL backend "
        f"(use one of: {', '.join(BACKENDS)}); {HOW_TO_FIX}"
    )


def _set_env(backend: str) -> None:
    os.environ["MUJOCO_GL"] = backend
    platform = BACKENDS[backend]
    if platform is None:
        os.environ.pop("PYOPENGL_PLATFORM", None)
    else:
        os.environ["PYOPENGL_PLATFORM"] = platform


def select_backend(requested: str | None = None) -> str:
    """Set `MUJOCO_GL` (and `PYOPENGL_PLATFORM`) for off-screen rendering; return the backend name.

    `requested` None honours an existing `MUJOCO_GL`, else picks EGL. Call before `mujoco` or
    `dm_control` is first imported; afterwards the backend is already bound and this only warns.
    Raises InputError for a value MuJoCo does not accept (MuJoCo itself would raise at import).
    """
    global _forced
    if requested is not None:
        backend, origin, forced = _normalise(requested), "the requested backend", True
    elif os.environ.get("MUJOCO_GL", "").strip():
        backend, origin, forced = _normalise(os.environ["MUJOCO_GL"]), "MUJOCO_GL", True
    else:
        backend, origin, forced = DEFAULT_BACKEND, "the default backend", False
    if backend not in BACKENDS:
        raise _invalid(backend, origin)
    bound = _bound_backend()
    if bound is not None and _normalise(bound) != backend:
        warnings.warn(
            f"mujoco was imported before select_backend(); its GL backend is already "
            f"{bound or 'glfw'!r}, so {backend!r} takes effect only in new processes",
            RuntimeWarning,
            stacklevel=2,
        )
    _forced = forced
    _set_env(backend)
    return backend


def ensure_backend() -> None:
    """Pick the default backend if nobody has chosen one and MuJoCo is not imported yet (no-op otherwise)."""
    if "mujoco" not in sys.modules and not os.environ.get("MUJOCO_GL", "").strip():
        select_backend()


def import_mjcf():  # -> the dm_control.mjcf module
    """`dm_control.mjcf`, imported without setting up dm_control's own renderer.

    Importing `dm_control.mjcf` imports `dm_control._render`, which opens the GL backend named by
    `MUJOCO_GL` at import time (and raises ImportError when EGL is broken, or prints GLFW warnings
    without a display). swarm-mj renders with `mujoco.Renderer` only, so dm_control's renderer is
    imported disabled: building, exporting and flying models never need GL. MuJoCo itself binds
    its backend first, from the real `MUJOCO_GL`, and tolerates a broken one until it renders.
    """
    if "dm_control._render" not in sys.modules:
        ensure_backend()
        import mujoco  # noqa: F401 - binds MuJoCo's backend from the real MUJOCO_GL

        saved = os.environ.get("MUJOCO_GL")
        os.environ["MUJOCO_GL"] = "disabled"
        try:
            import dm_control._render  # noqa: F401
        finally:
            if saved is None:
                os.environ.pop("MUJOCO_GL", None)
            else:
                os.environ["MUJOCO_GL"] = saved
    from dm_control import mjcf

    return mjcf


#: The shared library each backend loads; a missing one gives a clearer message than PyOpenGL's.
_LIBRARIES = {"egl": "EGL", "osmesa": "OSMesa"}


def _missing_library(backend: str) -> str | None:
    lib = _LIBRARIES.get(backend)
    if lib is not None and ctypes.util.find_library(lib) is None:
        return f"lib{lib}.so not found"
    return None


def _probe_subprocess(backend: str, timeout_s: float = 120.0) -> str | None:
    """Render one tiny frame in a fresh Python with `backend`; None on success, else the error text."""
    missing = _missing_library(backend)
    if missing is not None:
        return missing
    env = dict(os.environ)
    env["MUJOCO_GL"] = backend
    platform = BACKENDS[backend]
    if platform is None:
        env.pop("PYOPENGL_PLATFORM", None)
    else:
        env["PYOPENGL_PLATFORM"] = platform
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=timeout_s
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{type(exc).__name__}: {exc}"
    if proc.returncode == 0:
        return None
    lines = [ln.strip() for ln in (proc.stderr or proc.stdout).strip().splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit status {proc.returncode}"


def _probe_in_process() -> str | None:
    """Render one tiny frame with the backend MuJoCo has bound here; None on success, else the error."""
    try:
        import mujoco

        warnings.filterwarnings("ignore", module="glfw")  # GLFW's "no DISPLAY" warnings: we report the error
        xml = (
            '<mujoco><worldbody><light pos="0 0 3"/>'
            '<geom type="plane" size="2 2 0.1" rgba="0.8 0.8 0.8 1"/></worldbody></mujoco>'
        )
        model = mujoco.MjModel.from_xml_string(xml)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        with mujoco.Renderer(model, 32, 32) as renderer:
            renderer.update_scene(data)
            pixels = renderer.render()
        if int(pixels.max()) == 0:
            return "the probe frame came out all black"
    except Exception as exc:  # noqa: BLE001 - any failure here means "cannot render"; we report it
        return f"{type(exc).__name__}: {exc}"
    return None


def check_rendering() -> None:
    """Check that off-screen rendering works with the selected backend; fall back to OSMesa if allowed.

    If MuJoCo is not imported yet the check runs in a subprocess (so that a fallback can still
    change the backend here); otherwise it renders in this process. EGL that was not explicitly
    requested falls back to OSMesa when OSMesa works. Raises InputError with one message naming the
    backend, the error, and what to install or set.
    """
    value = os.environ.get("MUJOCO_GL", "").strip()
    if not value:
        select_backend()
        value = os.environ["MUJOCO_GL"]
    backend = _normalise(value)
    if backend not in BACKENDS:
        raise _invalid(backend, "MUJOCO_GL")

    bound = _bound_backend()
    if bound is None:
        error = _probe_subprocess(backend)
        if error is None:
            return
        if backend == "egl" and not _forced:
            fallback_error = _probe_subprocess("osmesa")
            if fallback_error is None:
                warnings.warn(f"EGL rendering failed ({error}); using OSMesa", RuntimeWarning, stacklevel=2)
                _set_env("osmesa")
                return
            raise InputError(
                f"off-screen rendering is impossible: MUJOCO_GL=egl failed ({error}) and the OSMesa "
                f"fallback failed ({fallback_error}); {HOW_TO_FIX}"
            )
        raise InputError(f"off-screen rendering is impossible: MUJOCO_GL={backend} failed ({error}); {HOW_TO_FIX}")

    bound_name = _normalise(bound) or "glfw"
    error = _probe_in_process()
    if error is None:
        return
    hint = ""
    if bound_name != "osmesa" and _probe_subprocess("osmesa") is None:
        hint = " (OSMesa works here: set MUJOCO_GL=osmesa before MuJoCo is imported)"
    raise InputError(
        f"off-screen rendering is impossible: MUJOCO_GL={bound_name} failed ({error}){hint}; {HOW_TO_FIX}"
    )
