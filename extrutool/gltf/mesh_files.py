"""OBJ, PLY and STL files as :class:`~extrutool.gltf.document.Document`: read through trimesh,
with an OBJ's MTL materials (diffuse colour and texture) carried over and nothing invented. A
PNG or JPEG texture is carried as the file's own bytes, not re-encoded from trimesh's decoding.

Imported by ``load_document`` only when it is given such a file: a glTF input never loads it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pygltflib

from extrutool.core.errors import InputError
from extrutool.core.fileio import check_file_size
from extrutool.core.images import CORE_IMAGE_TYPES, check_image_bytes, check_image_header, image_mime
from extrutool.gltf.constants import ELEMENT_ARRAY_BUFFER
from extrutool.gltf.document import Document, empty_document
from extrutool.gltf.mesh import checked_arrays, decode_mesh_text, given_normals, load_trimesh_scene, vertex_normals


def mesh_file_document(path: Path, suffix: str) -> Document:
    """An OBJ, PLY or STL file as a document: one node per mesh, with the attributes the file
    has (positions; normals, texture coordinates and vertex colours when given) and, for OBJ,
    the diffuse colour and texture of its MTL materials. Nothing is invented: trimesh's own
    export would add a placeholder material and texture to a file that has none."""
    import trimesh

    if suffix == ".obj":
        _check_obj_textures(path)
    scene = load_trimesh_scene(path)  # refuses a misnamed file (a PNG read as OBJ has no faces)
    text = decode_mesh_text(_head(path)) if suffix == ".obj" else ""
    has_mtl = "mtllib" in text
    document = empty_document(path)
    gltf = document.gltf
    materials: dict[int, int] = {}
    carried: dict[Path, int] = {}  # texture file -> image: materials sharing a texture share its bytes
    for node_name in scene.graph.nodes_geometry:
        matrix, geometry_name = scene.graph[node_name]
        geometry = scene.geometry[geometry_name]
        if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0:
            continue
        vertices, faces = checked_arrays(geometry, str(node_name), path)
        attributes = pygltflib.Attributes(POSITION=document.add_accessor(vertices.astype(np.float32), bounds=True))
        given = given_normals(geometry, len(vertices), str(node_name), path)
        if given is not None:
            length = np.linalg.norm(given, axis=1, keepdims=True)
            normals = np.where(length > 1e-12, given / np.maximum(length, 1e-30), vertex_normals(vertices, faces))
            attributes.NORMAL = document.add_accessor(normals.astype(np.float32))
        visual = geometry.visual
        uv = getattr(visual, "uv", None)
        if uv is not None and len(uv) == len(vertices):
            uv = np.asarray(uv, np.float64)
            if uv.ndim != 2 or uv.shape[1] < 2:  # an OBJ "vt" line with one number
                raise InputError(f"mesh {node_name!r} has texture coordinates with fewer than 2 components", path)
            if not np.isfinite(uv).all():
                raise InputError(f"mesh {node_name!r} has NaN or infinite texture coordinates", path)
            # trimesh keeps OBJ's bottom-left UV origin for every format; glTF's is top-left.
            attributes.TEXCOORD_0 = document.add_accessor(
                np.column_stack([uv[:, 0], 1.0 - uv[:, 1]]).astype(np.float32)
            )
        if getattr(visual, "kind", None) == "vertex":
            colors = np.asarray(visual.vertex_colors, np.uint8)
            if len(colors) == len(vertices):
                attributes.COLOR_0 = document.add_accessor(colors[:, :4].copy(), normalized=True)
        primitive = pygltflib.Primitive(
            attributes=attributes,
            indices=document.add_accessor(faces.reshape(-1).astype(np.uint32), target=ELEMENT_ARRAY_BUFFER),
        )
        material = getattr(visual, "material", None)
        if has_mtl and material is not None:
            key = id(material)
            if key not in materials:
                materials[key] = _obj_material(document, material, "map_Kd" in _mtl_text(path, text), path, carried)
            primitive.material = materials[key]
        gltf.meshes.append(pygltflib.Mesh(name=str(geometry_name), primitives=[primitive]))
        node = pygltflib.Node(mesh=len(gltf.meshes) - 1, name=str(node_name))
        matrix = np.asarray(matrix, np.float64)
        if not np.allclose(matrix, np.eye(4)):
            node.matrix = matrix.T.reshape(-1).tolist()
        gltf.nodes.append(node)
        gltf.scenes[0].nodes.append(len(gltf.nodes) - 1)
    if not gltf.meshes:
        raise InputError("mesh has no triangles", path)
    return document


def _check_obj_textures(path: Path) -> None:
    """trimesh decodes an OBJ's MTL textures itself (with PIL, which only warns of bombs): read
    each one's header first, against the image limits. Files outside the OBJ's folder are not
    looked at (trimesh does not load them either)."""
    text = decode_mesh_text(_head(path))
    for line in _mtl_text(path, text).splitlines():
        words = line.split()
        if not words or not words[0].lower().startswith("map_") or len(words) < 2:
            continue
        # trimesh reads map_Kd's whole rest of the line as the name (spaces and all); the last word
        # is the name after options such as "-s 1 1 1".
        for name in {line.strip()[len(words[0]) :].strip(), words[-1]}:
            texture = _texture_file(path, name)
            if texture is not None:
                check_image_header(texture, path, f"texture {name!r}")


def _head(path: Path, size: int = 1_000_000) -> bytes:
    """The first ``size`` bytes of ``path`` (where an OBJ's mtllib lines are looked for), read
    alone: a 200 MB OBJ is not read whole to look at its first megabyte."""
    with path.open("rb") as stream:
        return stream.read(size)


def _texture_file(path: Path, name: str) -> Path | None:
    """The file trimesh's resolver reads for the texture ``name`` of an OBJ at ``path``, when that
    is a file inside the OBJ's folder: the name, without a leading slash, or its last part."""
    folder = path.parent.resolve()
    for candidate in (name.strip(), name.strip().lstrip("/"), os.path.split(name)[-1]):
        if not candidate.strip():
            continue
        texture = _inside(folder, candidate.strip())
        if texture is None:
            continue  # trimesh refuses names that leave the folder, and tries the next
        if texture.exists():  # trimesh takes the first that exists, and fails if it is no file
            return texture if texture.is_file() else None
    return None


def _inside(folder: Path, name: str) -> Path | None:
    """``name`` resolved in ``folder`` when it stays inside it; None when it leaves it or names no
    possible file (a NUL character, a symbolic link loop, a name too long)."""
    try:
        resolved = (folder / name).resolve()
        return resolved if folder in resolved.parents else None
    except (OSError, ValueError, RuntimeError):
        return None


def _mtl_text(path: Path, obj_text: str) -> str:
    """The text of the MTL files an OBJ's ``mtllib`` lines name inside its folder (the first
    megabyte of each)."""
    texts = []
    folder = path.parent.resolve()
    for line in obj_text.splitlines():
        words = line.split(None, 1)
        if len(words) == 2 and words[0] == "mtllib":
            library = _inside(folder, words[1].strip())
            if library is not None and library.is_file():
                texts.append(decode_mesh_text(_head(library)))
    return "\n".join(texts)


def _obj_material(document: Document, material: object, textured: bool, path: Path, carried: dict[Path, int]) -> int:
    """A glTF material from an OBJ (MTL) material: diffuse colour, and its texture if it has one."""
    diffuse = np.asarray(getattr(material, "diffuse", (204, 204, 204, 255)), np.float64).reshape(-1)[:4]
    factor = (diffuse / 255.0 if diffuse.max() > 1.0 else diffuse).clip(0.0, 1.0).tolist()
    factor = (factor + [1.0] * 4)[:4]
    pbr = pygltflib.PbrMetallicRoughness(baseColorFactor=factor, metallicFactor=0.0, roughnessFactor=0.9)
    image = getattr(material, "image", None)
    if textured and image is not None:
        pbr.baseColorFactor = [1.0, 1.0, 1.0, factor[3]]
        source = _carried_texture(document, path, getattr(image, "info", {}).get("file_path"), carried)
        if source is None:  # a format glTF cannot hold (TGA, BMP, ...): trimesh's pixels, as PNG
            source = document.add_png(np.asarray(image.convert("RGBA")), "diffuse")
        document.gltf.textures.append(pygltflib.Texture(source=source))
        pbr.baseColorTexture = pygltflib.TextureInfo(index=len(document.gltf.textures) - 1)
    document.gltf.materials.append(pygltflib.Material(name=getattr(material, "name", None), pbrMetallicRoughness=pbr))
    return len(document.gltf.materials) - 1


def _carried_texture(document: Document, path: Path, name: object, carried: dict[Path, int]) -> int | None:
    """The texture file trimesh decoded (``name`` as the MTL gives it) as an image holding the
    file's own bytes, checked as every carried image is (file size, header within the image
    limits), and made once per file (``carried``); None when it is in a format glTF's core does
    not hold, or cannot be found again."""
    texture = _texture_file(path, name) if isinstance(name, str) else None
    if texture is None:
        return None
    if texture in carried:
        return carried[texture]
    check_file_size(texture, path, f"texture {name!r}")
    data = texture.read_bytes()
    mime = image_mime(data)
    if mime not in CORE_IMAGE_TYPES:  # glTF's core holds these as they are; others are converted
        return None
    check_image_bytes(data, path, f"texture {name!r}")  # the bytes carried, not the file read earlier
    document.gltf.images.append(pygltflib.Image(bufferView=document.add_view(data), mimeType=mime, name="diffuse"))
    carried[texture] = len(document.gltf.images) - 1
    return carried[texture]
