"""glTF: the document model, reading and checking assets, the material's extras schema, attaching
extrusion maps, fallback textures for other viewers, and the Khronos validator. No GL."""
