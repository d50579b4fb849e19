"""The JSON types of the glTF fields `gltf.py` reads, checked before pygltflib converts
them, so that a field of the wrong type is one line naming it
(`accessors[1].count is not an integer (got "VEC2")`) rather than the converter's
exception."""

from __future__ import annotations

import json


def is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


# The JSON types of the fields this reader uses (checked before pygltflib converts them, so
# that a wrong type is named by its field): "int", "num", "str", "bool", "obj", "ints", "nums".
_SCHEMA = {
    "accessors": {"bufferView": "int", "byteOffset": "int", "componentType": "int", "normalized": "bool",
                  "count": "int", "type": "str", "sparse": "obj", "min": "nums", "max": "nums"},
    "bufferViews": {"buffer": "int", "byteOffset": "int", "byteLength": "int", "byteStride": "int"},
    "buffers": {"uri": "str", "byteLength": "int"},
    "nodes": {"mesh": "int", "skin": "int", "camera": "int", "children": "ints", "matrix": "nums",
              "translation": "nums", "rotation": "nums", "scale": "nums", "weights": "nums", "name": "str",
              "extensions": "obj"},
    "meshes": {"primitives": "objs", "weights": "nums", "name": "str"},
    "cameras": {"type": "str", "perspective": "obj", "orthographic": "obj", "name": "str"},
    "scenes": {"nodes": "ints"},
    "materials": {"alphaMode": "str", "alphaCutoff": "num", "pbrMetallicRoughness": "obj", "doubleSided": "bool",
                  "emissiveFactor": "nums", "normalTexture": "obj", "occlusionTexture": "obj", "emissiveTexture": "obj",
                  "name": "str"},
    "textures": {"sampler": "int", "source": "int"},
    "images": {"uri": "str", "bufferView": "int", "mimeType": "str"},
    "samplers": {"wrapS": "int", "wrapT": "int", "magFilter": "int", "minFilter": "int"},
}
_NESTED = {
    ("cameras", "perspective"): {"yfov": "num", "aspectRatio": "num", "znear": "num", "zfar": "num"},
    ("cameras", "orthographic"): {"xmag": "num", "ymag": "num", "znear": "num", "zfar": "num"},
    ("meshes", "primitives"): {"attributes": "obj", "indices": "int", "mode": "int", "material": "int",
                               "targets": "objs", "extensions": "obj"},
    ("accessors", "sparse"): {"count": "int", "indices": "obj", "values": "obj"},
    ("materials", "pbrMetallicRoughness"): {"baseColorFactor": "nums", "metallicFactor": "num",
                                            "roughnessFactor": "num", "baseColorTexture": "obj",
                                            "metallicRoughnessTexture": "obj"},
    ("materials", "normalTexture"): {"index": "int", "texCoord": "int", "scale": "num"},
    ("materials", "occlusionTexture"): {"index": "int", "texCoord": "int", "strength": "num"},
    ("materials", "emissiveTexture"): {"index": "int", "texCoord": "int"},
}
_KIND_NAMES = {"int": "an integer", "num": "a number", "str": "a string", "bool": "true or false",
               "obj": "an object", "ints": "a list of integers", "nums": "a list of numbers",
               "objs": "a list of objects", "strs": "a list of names"}


def _kind_ok(value, kind: str) -> bool:
    if kind == "int":
        return is_int(value)
    if kind == "num":
        return is_number(value)
    if kind == "str":
        return isinstance(value, str)
    if kind == "bool":
        return isinstance(value, bool)
    if kind == "obj":
        return isinstance(value, dict)
    item = {"ints": is_int, "nums": is_number, "objs": lambda x: isinstance(x, dict),
            "strs": lambda x: isinstance(x, str)}[kind]
    return isinstance(value, list) and all(item(x) for x in value)


def _fields_problem(obj: dict, schema: dict, where: str) -> str | None:
    for key, kind in schema.items():
        if key in obj and obj[key] is not None and not _kind_ok(obj[key], kind):
            return f"{where}.{key} is not {_KIND_NAMES[kind]} (got {json.dumps(obj[key])[:40]})"
    return None


def schema_problem(raw: dict) -> str | None:
    """The first field of a wrong JSON type, as 'accessors[1].count is not an integer'."""
    top = {"scene": "int", "extensionsUsed": "strs", "extensionsRequired": "strs", "extensions": "obj",
           "asset": "obj"}
    for key, kind in top.items():
        if key in raw and not _kind_ok(raw[key], kind):
            return f"{key} is not {_KIND_NAMES[kind]}"
    if isinstance(raw.get("asset"), dict):
        problem = _fields_problem(raw["asset"], {"version": "str", "generator": "str", "copyright": "str",
                                                 "minVersion": "str"}, "asset")
        if problem:
            return problem
    for section, schema in _SCHEMA.items():
        items = raw.get(section)
        if items is None:
            continue
        if not isinstance(items, list):
            return f"{section} is not a list"
        for i, obj in enumerate(items):
            where = f"{section}[{i}]"
            if not isinstance(obj, dict):
                return f"{where} is not an object"
            problem = _fields_problem(obj, schema, where)
            if problem:
                return problem
            for (sec, key), nested in _NESTED.items():
                if sec != section or obj.get(key) is None:
                    continue
                for k, sub in enumerate(obj[key] if isinstance(obj[key], list) else [obj[key]]):
                    sub_where = f"{where}.{key}" + (f"[{k}]" if isinstance(obj[key], list) else "")
                    problem = _fields_problem(sub, nested, sub_where)
                    if problem:
                        return problem
            pbr = obj.get("pbrMetallicRoughness") if section == "materials" else None
            for part in ("baseColorTexture", "metallicRoughnessTexture"):
                if isinstance(pbr, dict) and isinstance(pbr.get(part), dict):
                    problem = _fields_problem(pbr[part], {"index": "int", "texCoord": "int", "extensions": "obj"},
                                              f"{where}.pbrMetallicRoughness.{part}")
                    if problem:
                        return problem
            sparse = obj.get("sparse") if section == "accessors" else None
            for part in ("indices", "values"):
                if isinstance(sparse, dict) and isinstance(sparse.get(part), dict):
                    problem = _fields_problem(sparse[part], {"bufferView": "int", "byteOffset": "int",
                                                             "componentType": "int"}, f"{where}.sparse.{part}")
                    if problem:
                        return problem
    return None
