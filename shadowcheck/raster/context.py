"""The one place that creates OpenGL contexts (headless, EGL) and owns GL objects.

`gl_context()` yields a `GL`: the moderngl context plus what every timing must
say about it (device, version, timer kind). Every GL object the raster package
creates goes through `GL.track`, so that an owner can release it and a test can
assert that nothing is left alive (`GL.live()`).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field

import moderngl

from shadowcheck.errors import InputError

TIMER_QUERY = "GL timer query"
TIMER_WALL = "wall clock after glFinish"
_SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "lavapipe", "software")


@dataclass(eq=False)
class GL:
    """A live context. ctx: moderngl.Context; device: GL_RENDERER; version: "4.5";
    software: True for Mesa's CPU rasterizers; timer: how `measure` times passes."""

    ctx: moderngl.Context
    device: str
    version: str
    software: bool
    timer: str
    default_framebuffer: moderngl.Framebuffer | None = field(default=None, repr=False)
    _objects: list = field(default_factory=list, repr=False)
    cache: dict = field(default_factory=dict, repr=False)  # per-context measured constants

    def track(self, obj):
        """Register a GL object (buffer, texture, program, ...) for release; returns it."""
        self._objects.append(obj)
        return obj

    def release(self, *objs) -> None:
        """Release tracked objects (idempotent)."""
        gone = {id(o) for o in objs if o is not None}
        if any(isinstance(o, moderngl.Framebuffer) for o in objs):
            # moderngl re-binds "the current framebuffer" when it creates the next one:
            # never leave a released one current.
            self.default_framebuffer.use()
        for obj in objs:
            if obj is not None:
                obj.release()
        self._objects = [o for o in self._objects if id(o) not in gone]

    @contextlib.contextmanager
    def scope(self):
        """Owner of temporary GL objects: `with gl.scope() as own: tex = own(ctx.texture(...))`
        releases everything `own` registered when the block ends (even on error)."""
        owned: list = []

        def own(obj):
            owned.append(self.track(obj))
            return obj

        try:
            yield own
        finally:
            self.release(*reversed(owned))

    def live(self) -> list:
        """Tracked objects that have not been released."""
        return [o for o in self._objects if type(o.mglo).__name__ != "InvalidObject"]

    def check_error(self, where: str = "") -> None:
        err = self.ctx.error
        if err != "GL_NO_ERROR":
            raise RuntimeError(f"OpenGL error {err}{' in ' + where if where else ''}")

    @contextlib.contextmanager
    def measure(self, timings: dict, name: str):
        """Time the GL work issued in the block into timings[name] (seconds):
        a GL timer query on hardware, wall clock after glFinish on software GL."""
        if self.software:
            self.ctx.finish()
            t0 = time.perf_counter()
            yield
            self.ctx.finish()
            timings[name] = time.perf_counter() - t0
        else:
            query = self.ctx.query(time=True)
            try:
                with query:
                    yield
                timings[name] = query.elapsed * 1e-9
            finally:
                query.release()


@contextlib.contextmanager
def gl_context(*, backend: str = "egl"):
    """Create a headless OpenGL >= 4.5 context; release it (and anything still
    tracked) on exit. Raises InputError with one line when no context can be made."""
    try:
        ctx = moderngl.create_standalone_context(backend=backend, require=450)
    except Exception as exc:  # noqa: BLE001 - any failure here means "no usable GL"
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(
            f"no headless OpenGL 4.5 context ({backend}): {msg}; install Mesa's EGL (libegl1, libgl1-mesa-dri)"
        ) from exc
    renderer = ctx.info.get("GL_RENDERER", "unknown")
    software = any(s in renderer.lower() for s in _SOFTWARE_RENDERERS)
    code = ctx.version_code
    gl = GL(
        ctx=ctx,
        device=renderer,
        version=f"{code // 100}.{code % 100 // 10}",
        software=software,
        timer=TIMER_WALL if software else TIMER_QUERY,
        default_framebuffer=ctx.detect_framebuffer(0),
    )
    try:
        yield gl
    finally:
        gl.release(*reversed(gl._objects))
        gl.cache.clear()
        ctx.release()
