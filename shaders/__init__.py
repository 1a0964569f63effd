"""GLSL sources of the renderer, shipped in the package as ``extrutool.shaders``."""
