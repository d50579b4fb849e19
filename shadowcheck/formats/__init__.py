"""Scene formats other than Mitsuba XML, read into the same pieces the XML loader makes
(numpy only; `shadowcheck.truth.loader.load_scene` dispatches on the file's extension and
re-centres, validates and hashes every format alike).

| module | format |
| --- | --- |
| `gltf.py` | glTF 2.0 (`.gltf` JSON with buffers, `.glb` binary) |
| `gltf_schema.py` | the JSON types of the glTF fields `gltf.py` reads (errors that name the field) |
"""
