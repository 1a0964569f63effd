"""Bake: shape image -> extrusion map (the paper's RGBA layout), with its distance transforms, kernels,
file format, atlases and cone maps. No glTF, no GL."""
