"""glTF 2.0's numeric codes and the extension names extrutool reads or writes, declared once.
(The glTF file suffixes are :data:`extrutool.core.fileio.GLTF_FILE_SUFFIXES`: checking a path
needs no numpy.)"""

import numpy as np

ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963  # bufferView targets
NEAREST, LINEAR, LINEAR_MIPMAP_LINEAR, REPEAT = 9728, 9729, 9987, 10497  # sampler filters and wrap
NEAREST_MIPMAP_NEAREST, LINEAR_MIPMAP_NEAREST, NEAREST_MIPMAP_LINEAR = 9984, 9985, 9986
CLAMP_TO_EDGE, MIRRORED_REPEAT = 33071, 33648
MAG_FILTERS = (NEAREST, LINEAR)  # what a sampler's magFilter may be
MIN_FILTERS = (*MAG_FILTERS, NEAREST_MIPMAP_NEAREST, LINEAR_MIPMAP_NEAREST, NEAREST_MIPMAP_LINEAR, LINEAR_MIPMAP_LINEAR)
WRAP_MODES = (REPEAT, CLAMP_TO_EDGE, MIRRORED_REPEAT)
TRIANGLE_MODES = (None, 4)  # primitive modes that are triangle lists: TRIANGLES, or no mode given

#: Accessor types and their number of components.
ACCESSOR_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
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
DRACO_MESH_COMPRESSION = "KHR_draco_mesh_compression"
EXT_MESHOPT_COMPRESSION = "EXT_meshopt_compression"
KHR_MESHOPT_COMPRESSION = "KHR_meshopt_compression"
#: Geometry compression the reader decodes (extrutool.gltf.compression); apply and unwrap
#: write what they decoded uncompressed.
COMPRESSION_EXTENSIONS = (DRACO_MESH_COMPRESSION, EXT_MESHOPT_COMPRESSION, KHR_MESHOPT_COMPRESSION)

TEXTURE_WEBP = "EXT_texture_webp"
TEXTURE_BASISU = "KHR_texture_basisu"
TEXTURE_AVIF = "EXT_texture_avif"

#: Extensions the readers understand; an asset *requiring* any other is refused. Quantized
#: attributes (KHR_mesh_quantization) are integer accessors, which the reader converts anyway;
#: the two material extensions are read into :class:`~extrutool.gltf.materials.SurfaceMaterial`;
#: compressed geometry is decoded on read; WebP images are decoded as PNG and JPEG are.
SUPPORTED_REQUIRED_EXTENSIONS = frozenset(
    {
        TEXTURE_TRANSFORM,
        MESH_QUANTIZATION,
        MATERIALS_UNLIT,
        MATERIALS_EMISSIVE_STRENGTH,
        TEXTURE_WEBP,
        *COMPRESSION_EXTENSIONS,
    }
)
#: Extensions known to refer to no accessor or bufferView: steps that renumber or drop
#: bufferViews (pruning, decompressing) are safe alongside them, and only them.
VIEW_FREE_EXTENSIONS = frozenset(
    {
        TEXTURE_TRANSFORM,
        MESH_QUANTIZATION,
        MATERIALS_UNLIT,
        MATERIALS_EMISSIVE_STRENGTH,
        "KHR_materials_ior",
        "KHR_materials_specular",
        "KHR_materials_clearcoat",
        "KHR_materials_sheen",
        "KHR_materials_transmission",
        "KHR_materials_volume",
        "KHR_materials_iridescence",
        "KHR_materials_anisotropy",
        "KHR_lights_punctual",
        TEXTURE_BASISU,
        TEXTURE_WEBP,
    }
)
#: Required extensions that ``apply`` and ``unwrap`` carry through unread: images in formats
#: extrutool does not decode, which those commands never decode (the preview refuses them).
CARRIED_REQUIRED_EXTENSIONS = frozenset({TEXTURE_BASISU, TEXTURE_AVIF})
#: What to do about an asset that requires an extension extrutool does not read.
UNSUPPORTED_EXTENSION_ADVICE = {
    TEXTURE_BASISU: "extrutool decodes PNG, JPEG and WebP images, not KTX2: preview the asset from before its "
    "textures were compressed, or compress them to WebP instead",
    TEXTURE_AVIF: "extrutool decodes PNG, JPEG and WebP images, not AVIF: convert them "
    "(extrutool gltf-transform webp IN OUT)",
    "KHR_materials_pbrSpecularGlossiness": "extrutool shades metallic-roughness: convert the materials "
    "(extrutool gltf-transform metalrough IN OUT)",
}


#: Materials, as the preview reads them (extrutool.gltf.materials), declared here so that the
#: renderer's feature key names them without loading the glTF reader.
ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")
#: The material's texture slots, in the order the shaders bind them.
TEXTURE_SLOTS = ("base_color", "metallic_roughness", "normal", "occlusion", "emissive")
#: UV sets a primitive's material textures may use (TEXCOORD_0 to TEXCOORD_3).
MAX_UV_SETS = 4
