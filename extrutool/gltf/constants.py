"""glTF 2.0's numeric codes and the extension names extrutool reads or writes, declared once."""

ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963  # bufferView targets
NEAREST, LINEAR, LINEAR_MIPMAP_LINEAR, REPEAT = 9728, 9729, 9987, 10497  # sampler filters and wrap
TRIANGLES = 4  # primitive mode (the default when a primitive gives none)

TEXTURE_TRANSFORM = "KHR_texture_transform"
MESH_QUANTIZATION = "KHR_mesh_quantization"

#: Extensions the readers understand; an asset *requiring* any other is refused. Quantized
#: attributes (KHR_mesh_quantization) are integer accessors, which the reader converts anyway.
SUPPORTED_REQUIRED_EXTENSIONS = frozenset({TEXTURE_TRANSFORM, MESH_QUANTIZATION})
