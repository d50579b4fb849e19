"""Importing Mitsuba with the right variant, once per process."""

from __future__ import annotations

import os

from shadowcheck.truth import llvm

_state: dict = {}


def mitsuba():
    """The mitsuba module with a variant set: cuda_ad_rgb where a GPU works,
    else llvm_ad_rgb. SHADOWCHECK_VARIANT overrides the choice."""
    if "mi" in _state:
        return _state["mi"]
    wanted = os.environ.get("SHADOWCHECK_VARIANT")
    if wanted is None or wanted.startswith("llvm"):
        llvm.configure()
    import mitsuba as mi

    choices = [wanted] if wanted else ["cuda_ad_rgb", "llvm_ad_rgb"]
    errors = []
    for name in choices:
        try:
            if name.startswith("llvm"):
                llvm.configure()
            mi.set_variant(name)
            _state["mi"], _state["variant"] = mi, name
            return mi
        except (ImportError, AttributeError, RuntimeError) as exc:  # no CUDA driver, no LLVM, ...
            errors.append(f"{name}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
    from shadowcheck.errors import InputError

    raise InputError("no usable Mitsuba variant (" + "; ".join(errors) + f"); {llvm.INSTALL_HINT}")


def variant_name() -> str:
    mitsuba()
    return _state["variant"]


def versions() -> dict[str, str]:
    mi = mitsuba()
    import drjit as dr

    return {"mitsuba": mi.__version__, "drjit": dr.__version__, "variant": _state["variant"]}
