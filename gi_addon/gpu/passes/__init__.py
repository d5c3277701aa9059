"""One module per shading pass. Each holds its program (`PassProgram`: shader file, libraries,
outputs and its own parameter block) and a `run` that draws it over a G-buffer into the view's
buffers (`gpu/renderer.py ViewBuffers`). Light passes add into their targets."""

# images.glsl brings the scene's node programs after it (gpu/shaders.py library).
MATERIAL_LIBRARIES = ("fresnel.glsl", "brdf.glsl", "images.glsl", "materials.glsl", "samples.glsl")
# What the VPL passes (vpl.py, vpl_triage.py) read: their libraries and shared parameters.
VPL_LIBRARIES = MATERIAL_LIBRARIES + ("objects.glsl", "vpl_common.glsl")
VPL_SHADING = (("first", "int"), ("count", "int"), ("clamp_distance", "float"), ("min_roughness", "float"),
               ("interleave", "ivec4"))
