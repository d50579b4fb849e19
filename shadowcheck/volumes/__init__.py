"""Shadow volumes, numpy only: the edge-adjacency structure of each mesh (built once per
scene) and, per light, the faces of the volumes the raster counts (`geometry.py`).
The GL pass that counts them is `shadowcheck.raster.techniques.volumes`."""
