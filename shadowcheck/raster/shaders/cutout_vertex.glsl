// Vertex side of the cut-out variant (CUTOUT): the texture coordinate and slot of each vertex
// (raster/cutouts.py lays them out) passed on to the fragment stage's alpha test (cutout.glsl).
// pass_cutout() copies them; without CUTOUT it does nothing.
#ifdef CUTOUT
in vec2 in_uv;       // the cut-out's texture coordinate
in int in_cut;       // its slot, -1: opaque
out vec2 v_uv;
flat out int v_cut;

void pass_cutout() {
    v_uv = in_uv;
    v_cut = in_cut;
}
#else
void pass_cutout() {}
#endif
