"""The moderngl renderer: the only code in the project that imports moderngl.

- `context.gl_context()`: a headless GL 4.5 context and the owner of GL objects;
- `gbuffer.RasterScene`: the scene's triangles on the GPU; `.gbuffer(view)` and
  `.shadow(view, light, config)` (passes in `shadowmap`);
- `readback.read_texture`: GL -> numpy, the one place rows are flipped;
- `shader_source`: the package-data .glsl files, variants by injected #defines.
"""

from __future__ import annotations

import re
from importlib import resources

_INCLUDE = re.compile(r'^\s*#pragma\s+include\s+"([^"]+)"\s*$', re.MULTILINE)


def _read(name: str) -> str:
    # Shaders are package data matching shaders/*.glsl (pyproject): X_vs.glsl / X_fs.glsl.
    # The older names X.vert / X.frag still resolve to them.
    if name.endswith(".vert"):
        name = name[: -len(".vert")] + "_vs.glsl"
    elif name.endswith(".frag"):
        name = name[: -len(".frag")] + "_fs.glsl"
    return resources.files("shadowcheck.raster").joinpath("shaders", name).read_text()


def shader_source(name: str, defines: dict | None = None) -> str:
    """The text of shaders/<name> with `#pragma include "x.glsl"` lines expanded and
    `#define KEY VALUE` lines injected right after `#version` (VALUE None: a bare
    #define)."""
    text = _INCLUDE.sub(lambda m: _read(m.group(1)), _read(name))
    lines = text.splitlines()
    if not lines or not lines[0].startswith("#version"):
        raise ValueError(f"shader {name}: first line must be #version")
    inject = [f"#define {k}" if v is None else f"#define {k} {v}" for k, v in sorted((defines or {}).items())]
    return "\n".join([lines[0], *inject, *lines[1:]]) + "\n"


def __getattr__(name):  # lazy, so `import shadowcheck.raster` stays cheap
    if name == "RasterScene":
        from shadowcheck.raster.gbuffer import RasterScene

        return RasterScene
    if name == "gl_context":
        from shadowcheck.raster.context import gl_context

        return gl_context
    raise AttributeError(name)


__all__ = ["RasterScene", "gl_context", "shader_source"]
