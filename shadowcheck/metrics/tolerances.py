"""Named tolerances used by the metrics (one place, no bare numbers elsewhere)."""

# Raster visibility at or above this counts as lit (PCF gives fractions).
LIT_THRESHOLD = 0.5

# Acne: a false shadow counts as self-shadowing when the stored depth lies within
# the receiver's own depth extent over this many texels (nearest-texel lookups
# land up to sqrt(2)/2 texel from the pixel; one texel covers that with margin).
ACNE_TEXELS = 1.0

# Peter-panning: a false light counts as leaking through a contact when the true
# occluder is within the effective bias plus this many texel footprints.
PETER_PAN_TEXELS = 1.0

# tan(angle to the light) is clamped here so grazing receivers do not make the
# acne extent infinite.
MAX_SLOPE = 1.0e3

# Relative float32 slack for depth comparisons in the taxonomy.
DEPTH_SLACK = 1.0e-6

# SSIM: Gaussian window as in Wang et al. 2004 (the skimage gaussian_weights mode).
SSIM_SIGMA = 1.5
