"""glTF 2.0's numeric codes, the extension names extrutool reads or writes, and the glTF file
suffixes, declared once."""

import numpy as np

ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963  # bufferView targets
NEAREST, LINEAR, LINEAR_MIPMAP_LINEAR, REPEAT = 9728, 9729, 9987, 10497  # sampler filters and wrap
NEAREST_MIPMAP_NEAREST, LINEAR_MIPMAP_NEAREST, NEAREST_MIPMAP_LINEAR = 9984, 9985, 9986
CLAMP_TO_EDGE, MIRRORED_REPEAT = 33071, 33648
MAG_FILTERS = (NEAREST, LINEAR)  # what a sampler's magFilter may be
MIN_FILTERS = (*MAG_FILTERS, NEAREST_MIPMAP_NEAREST, LINEAR_MIPMAP_NEAREST, NEAREST_MIPMAP_LINEAR, LINEAR_MIPMAP_LINEAR)
WRAP_MODES = (REPEAT, CLAMP_TO_EDGE, MIRRORED_REPEAT)
TRIANGLE_MODES = (None, 4)  # primitive modes that are triangle lists: TRIANGLES, or no mode given

#: Accessor componentType codes and the numpy types they decode to.
COMPONENT_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
INDEX_COMPONENT_TYPES = (5121, 5123, 5125)  # unsigned byte, short and int: what indices may be
FLOAT_COMPONENT = 5126
#: What COLOR_0 may be: float, or unsigned byte or short, normalized.
COLOR_COMPONENT_TYPES = (5121, 5123, FLOAT_COMPONENT)

TEXTURE_TRANSFORM = "KHR_texture_transform"
MESH_QUANTIZATION = "KHR_mesh_quantization"
MATERIALS_UNLIT = "KHR_materials_unlit"
MATERIALS_EMISSIVE_STRENGTH = "KHR_materials_emissive_strength"

#: Extensions the readers understand; an asset *requiring* any other is refused. Quantized
#: attributes (KHR_mesh_quantization) are integer accessors, which the reader converts anyway;
#: the two material extensions are read into :class:`~extrutool.gltf.materials.SurfaceMaterial`.
SUPPORTED_REQUIRED_EXTENSIONS = frozenset(
    {TEXTURE_TRANSFORM, MESH_QUANTIZATION, MATERIALS_UNLIT, MATERIALS_EMISSIVE_STRENGTH}
)

GLTF_SUFFIXES = (".glb", ".gltf")

#: Materials, as the preview reads them (extrutool.gltf.materials), declared here so that the
#: renderer's feature key names them without loading the glTF reader.
ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")
#: The material's texture slots, in the order the shaders bind them.
TEXTURE_SLOTS = ("base_color", "metallic_roughness", "normal", "occlusion", "emissive")
#: UV sets a primitive's material textures may use (TEXCOORD_0 to TEXCOORD_3).
MAX_UV_SETS = 4
