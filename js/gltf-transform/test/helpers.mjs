// Test assets shaped like the ones `extrutool apply` writes, and what the tests check them with.
// Everything here is independent of the code under test: the PNGs are encoded by hand, the
// digests computed from the pixels the test made, the links written into the JSON directly, and
// outputs are read from their GLB bytes, not through the extension.

import assert from 'node:assert/strict';
import crypto from 'node:crypto';
import zlib from 'node:zlib';
import { Document, Logger, NodeIO } from '@gltf-transform/core';
import { ALL_EXTENSIONS } from '@gltf-transform/extensions';

export const NEAREST = 9728;
export const LINEAR = 9729;
export const REPEAT = 10497;
export const CLAMP_TO_EDGE = 33071;
export const OUR_NAME = 'EXTRUTOOL_materials_extrusion';

// ---------------------------------------------------------------------------------------------
// Images.

const CRC_TABLE = Array.from({ length: 256 }, (_, n) => {
	let c = n;
	for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
	return c >>> 0;
});

function crc32(bytes) {
	let c = 0xffffffff;
	for (const b of bytes) c = CRC_TABLE[(c ^ b) & 0xff] ^ (c >>> 8);
	return (c ^ 0xffffffff) >>> 0;
}

export function chunk(type, data) {
	const out = Buffer.alloc(12 + data.length);
	out.writeUInt32BE(data.length, 0);
	out.write(type, 4, 'ascii');
	Buffer.from(data).copy(out, 8);
	out.writeUInt32BE(crc32(out.subarray(4, 8 + data.length)), 8 + data.length);
	return out;
}

/**
 * An 8-bit PNG (RGB or RGBA) of the given pixels, rows top first; each row with filter 0 (or
 * `filter` where given, to exercise a decoder's other filters: 1 Sub, 2 Up).
 */
export function encodePNG(width, height, channels, pixels, filter = 0) {
	const ihdr = Buffer.alloc(13);
	ihdr.writeUInt32BE(width, 0);
	ihdr.writeUInt32BE(height, 4);
	ihdr[8] = 8;
	ihdr[9] = channels === 4 ? 6 : 2;
	const stride = width * channels;
	const raw = Buffer.alloc(height * (stride + 1));
	for (let y = 0; y < height; y++) {
		raw[y * (stride + 1)] = filter;
		for (let i = 0; i < stride; i++) {
			const value = pixels[y * stride + i];
			const left = i >= channels ? pixels[y * stride + i - channels] : 0;
			const up = y > 0 ? pixels[(y - 1) * stride + i] : 0;
			const predictor = filter === 1 ? left : filter === 2 ? up : 0;
			raw[y * (stride + 1) + 1 + i] = (value - predictor) & 0xff;
		}
	}
	const signature = Buffer.from([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]);
	return new Uint8Array(
		Buffer.concat([signature, chunk('IHDR', ihdr), chunk('IDAT', zlib.deflateSync(raw)), chunk('IEND', Buffer.alloc(0))]),
	);
}

/** Deterministic, non-uniform pixels (every channel varies), different for each seed. */
export function pattern(width, height, channels, seed) {
	const pixels = new Uint8Array(width * height * channels);
	let state = seed * 2654435761;
	for (let i = 0; i < pixels.length; i++) {
		state = (state * 1103515245 + 12345) >>> 0;
		pixels[i] = (state >>> 16) & 0xff;
	}
	return pixels;
}

/** extrutool's digest of RGBA8 texels (extrutool/gltf/identity.py texel_digest). */
export function digestRGBA8(width, height, rgba) {
	const hash = crypto.createHash('sha256');
	hash.update(`extrutool texels ${width}x${height} rgba8\n`);
	hash.update(rgba);
	return `sha256:${hash.digest('hex')}`;
}

// ---------------------------------------------------------------------------------------------
// GLB.

/** Packs glTF JSON and one binary chunk as a GLB. */
export function packGLB(json, bin) {
	const jsonBytes = Buffer.from(JSON.stringify(json));
	const jsonChunk = Buffer.concat([jsonBytes, Buffer.alloc((4 - (jsonBytes.length % 4)) % 4, 0x20)]);
	const binChunk = Buffer.concat([Buffer.from(bin), Buffer.alloc((4 - (bin.byteLength % 4)) % 4)]);
	const header = Buffer.alloc(12);
	header.writeUInt32LE(0x46546c67, 0);
	header.writeUInt32LE(2, 4);
	header.writeUInt32LE(12 + 8 + jsonChunk.length + 8 + binChunk.length, 8);
	const chunkHeader = (length, type) => {
		const out = Buffer.alloc(8);
		out.writeUInt32LE(length, 0);
		out.writeUInt32LE(type, 4);
		return out;
	};
	return new Uint8Array(
		Buffer.concat([header, chunkHeader(jsonChunk.length, 0x4e4f534a), jsonChunk, chunkHeader(binChunk.length, 0x004e4942), binChunk]),
	);
}

/** The JSON of a GLB and a reader of its images' bytes. */
export function parseGLB(glb) {
	const bytes = Buffer.from(glb.buffer, glb.byteOffset, glb.byteLength);
	assert.equal(bytes.readUInt32LE(0), 0x46546c67, 'output is not a GLB');
	const jsonLength = bytes.readUInt32LE(12);
	const json = JSON.parse(bytes.subarray(20, 20 + jsonLength).toString('utf8'));
	const bin = bytes.subarray(20 + jsonLength + 8);
	const image = (index) => {
		const imageDef = json.images[index];
		const view = json.bufferViews[imageDef.bufferView];
		const start = view.byteOffset || 0;
		return { bytes: bin.subarray(start, start + view.byteLength), mimeType: imageDef.mimeType };
	};
	return { json, image, bin };
}

// ---------------------------------------------------------------------------------------------
// The asset.

const SIZE = 16; // texels a side: small, and a multiple of 4 (KTX2's block size)

function quad(document, buffer, name, offset, uvSets) {
	const positions = new Float32Array([0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0].map((v, i) => v + (i % 3 === 0 ? offset : 0)));
	const normals = new Float32Array([0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1]);
	const primitive = document
		.createPrimitive()
		.setAttribute('POSITION', document.createAccessor().setType('VEC3').setArray(positions).setBuffer(buffer))
		.setAttribute('NORMAL', document.createAccessor().setType('VEC3').setArray(normals).setBuffer(buffer))
		.setIndices(document.createAccessor().setType('SCALAR').setArray(new Uint16Array([0, 1, 2, 0, 2, 3])).setBuffer(buffer));
	uvSets.forEach((uvs, set) => {
		primitive.setAttribute(`TEXCOORD_${set}`, document.createAccessor().setType('VEC2').setArray(new Float32Array(uvs)).setBuffer(buffer));
	});
	return document.createMesh(name).addPrimitive(primitive);
}

const UNIT_SQUARE = [0, 1, 1, 1, 1, 0, 0, 0];
// An unwrapped atlas's UVs (a second set): not the unit square, so a swapped set shows.
const ATLAS_UVS = [0.1, 0.9, 0.45, 0.9, 0.45, 0.55, 0.1, 0.55];

/**
 * A multi-material asset as `extrutool apply` writes them, as GLB bytes, and what each
 * extruded material must keep:
 * - "box" and "box twin": version 1, one extrusion map, identical but for their names (dedup
 *   merges them), a fallback shape mask (marked in its texture definition) and normal map;
 * - "tile a" and "tile b": version 2 atlas tiles sharing one map, different mapRegion;
 * - "charted": version 3 with a floor and a chart map, both in the unwrapped UV set
 *   TEXCOORD_1, with an unused TEXCOORD_0 (prune removes it and renumbers the set);
 * - "plain": no extrutool extras, a colour texture of its own.
 * The map textures are named only by extras, and written last, as their own texture
 * definitions with NEAREST samplers (the chart map's CLAMP_TO_EDGE).
 */
export async function makeAsset() {
	const document = new Document().setLogger(new Logger(Logger.Verbosity.SILENT));
	const buffer = document.createBuffer();
	const png = (name, channels, seed) => {
		const pixels = pattern(SIZE, SIZE, channels, seed);
		const bytes = encodePNG(SIZE, SIZE, channels, pixels, seed % 3);
		return { texture: document.createTexture(name).setImage(bytes).setMimeType('image/png'), pixels, bytes };
	};
	const mask = png('shape mask', 4, 1);
	const normals = png('shape normals', 3, 2);
	const tileColour = png('tile colour', 3, 3);
	const plainColour = png('plain colour', 3, 4);
	const maps = {
		box: png('extrusion map', 4, 10),
		atlas: png('atlas map', 4, 11),
		charted: png('charted map', 4, 12),
		chart: png('chart map', 4, 13),
	};

	const scene = document.createScene('scene');
	const root = document.createNode('root');
	scene.addChild(root);
	const place = (mesh, material) => {
		mesh.listPrimitives()[0].setMaterial(material);
		root.addChild(document.createNode(mesh.getName()).setMesh(mesh).setTranslation([0, 0, 1]));
	};
	const boxLike = (name) =>
		document
			.createMaterial(name)
			.setAlphaMode('MASK')
			.setBaseColorTexture(mask.texture)
			.setNormalTexture(normals.texture);
	place(quad(document, buffer, 'box', 0, [UNIT_SQUARE]), boxLike('box'));
	place(quad(document, buffer, 'box twin', 2, [UNIT_SQUARE]), boxLike('box twin'));
	place(quad(document, buffer, 'tile a', 4, [UNIT_SQUARE]), document.createMaterial('tile a').setBaseColorTexture(tileColour.texture));
	place(quad(document, buffer, 'tile b', 6, [UNIT_SQUARE]), document.createMaterial('tile b').setBaseColorTexture(tileColour.texture));
	const charted = document.createMaterial('charted').setNormalTexture(normals.texture);
	place(quad(document, buffer, 'charted', 8, [UNIT_SQUARE, ATLAS_UVS]), charted);
	charted.getNormalTextureInfo().setTexCoord(1);
	place(quad(document, buffer, 'plain', 10, [UNIT_SQUARE]), document.createMaterial('plain').setBaseColorTexture(plainColour.texture));

	const jsonDoc = await new NodeIO().setLogger(new Logger(Logger.Verbosity.SILENT)).writeJSON(document, { format: 'GLB' });
	const { json } = jsonDoc;
	const bin = Object.values(jsonDoc.resources)[0];
	const imageIndex = (texture) => document.getRoot().listTextures().indexOf(texture);

	// What apply writes and gltf-transform does not: the fallback mark on the mask's texture
	// definition, the maps' samplers and texture definitions, and the links in extras.
	for (const textureDef of json.textures) {
		if (textureDef.source === imageIndex(mask.texture)) {
			textureDef.name = 'shape mask';
			textureDef.extras = { extrutool: { fallback: true } };
		}
	}
	json.samplers.push({ magFilter: NEAREST, minFilter: NEAREST, wrapS: REPEAT, wrapT: REPEAT });
	const repeat = json.samplers.length - 1;
	json.samplers.push({ magFilter: NEAREST, minFilter: NEAREST, wrapS: CLAMP_TO_EDGE, wrapT: CLAMP_TO_EDGE });
	const clamp = json.samplers.length - 1;
	// The maps' texture definitions go first, as apply writes them, so that glTF Transform's
	// writer (which numbers the materials' textures first) must renumber them.
	const mapDefs = [
		[maps.box, repeat],
		[maps.atlas, repeat],
		[maps.charted, repeat],
		[maps.chart, clamp],
	].map(([map, sampler]) => ({ source: imageIndex(map.texture), sampler, name: map.texture.getName() }));
	for (const materialDef of json.materials) {
		for (const info of [
			materialDef.pbrMetallicRoughness?.baseColorTexture,
			materialDef.pbrMetallicRoughness?.metallicRoughnessTexture,
			materialDef.normalTexture,
			materialDef.occlusionTexture,
			materialDef.emissiveTexture,
		]) {
			if (info) info.index += mapDefs.length;
		}
	}
	json.textures = [...mapDefs, ...json.textures];
	const [boxTexture, atlasTexture, chartedTexture, chartTexture] = [0, 1, 2, 3];
	const digest = (map) => digestRGBA8(SIZE, SIZE, map.pixels);
	const common = {
		depth: 0.08,
		maxDistance: 64.0,
		mapSize: [SIZE, SIZE],
		distanceMethod: 'exact',
		tiles: [1.0, 1.0],
		tileable: false,
		maxSteps: 64,
		outward: 0.0,
	};
	const boxExtras = {
		version: 1,
		extrusionMap: { index: boxTexture, texCoord: 0, digest: digest(maps.box) },
		...common,
	};
	const extras = {
		box: boxExtras,
		'box twin': boxExtras,
		'tile a': {
			version: 2,
			extrusionMap: { index: atlasTexture, texCoord: 0, digest: digest(maps.atlas) },
			...common,
			mapSize: [SIZE / 2, SIZE],
			mapRegion: [0, 0, SIZE / 2, SIZE],
		},
		'tile b': {
			version: 2,
			extrusionMap: { index: atlasTexture, texCoord: 0, digest: digest(maps.atlas) },
			...common,
			mapSize: [SIZE / 2, SIZE],
			mapRegion: [SIZE / 2, 0, SIZE / 2, SIZE],
			outward: 1.5,
		},
		charted: {
			version: 3,
			extrusionMap: { index: chartedTexture, texCoord: 1, digest: digest(maps.charted) },
			...common,
			floor: true,
			chartMap: { index: chartTexture, digest: digest(maps.chart) },
		},
	};
	for (const materialDef of json.materials) {
		if (extras[materialDef.name]) materialDef.extras = { extrutool: structuredClone(extras[materialDef.name]) };
	}
	return {
		glb: packGLB(json, bin),
		extras,
		// Which original map bytes each link must name.
		linked: {
			box: { extrusionMap: maps.box.bytes },
			'box twin': { extrusionMap: maps.box.bytes },
			'tile a': { extrusionMap: maps.atlas.bytes },
			'tile b': { extrusionMap: maps.atlas.bytes },
			charted: { extrusionMap: maps.charted.bytes, chartMap: maps.chart.bytes },
		},
		atlasUVs: ATLAS_UVS,
	};
}

// ---------------------------------------------------------------------------------------------
// Checks.

/**
 * Asserts that every extruded material of the output keeps its maps: each link names a texture
 * whose image has the original map's PNG bytes, sampled NEAREST (the chart map clamped), and
 * every other extras field is unchanged (`texCoordMay` lets the extrusion's UV set number change,
 * for prune). `required` names materials that must all be there (dedup may merge "box twin").
 */
export function assertMapsKept(glb, asset, { required = ['box', 'tile a', 'tile b', 'charted'], texCoordMay = false } = {}) {
	const { json, image } = parseGLB(glb);
	assert.ok(!(json.extensionsUsed || []).includes(OUR_NAME), 'the extension name must not reach extensionsUsed');
	assert.ok(!(json.extensionsRequired || []).includes(OUR_NAME), 'the extension name must not reach extensionsRequired');
	const seen = [];
	for (const materialDef of json.materials) {
		const ours = materialDef.extras?.extrutool;
		const expected = asset.extras[materialDef.name];
		if (!expected) {
			assert.equal(ours, undefined, `material "${materialDef.name}" gained extrutool extras`);
			continue;
		}
		assert.ok(ours, `material "${materialDef.name}" lost its extrutool extras`);
		seen.push(materialDef.name);
		const withoutLinks = (e) => {
			const copy = structuredClone(e);
			delete copy.extrusionMap.index;
			if (texCoordMay) delete copy.extrusionMap.texCoord;
			if (copy.chartMap) delete copy.chartMap.index;
			return copy;
		};
		assert.deepEqual(withoutLinks(ours), withoutLinks(expected), `material "${materialDef.name}": extras changed`);
		for (const [field, original] of Object.entries(asset.linked[materialDef.name])) {
			const where = `material "${materialDef.name}" ${field}`;
			const textureDef = json.textures?.[ours[field].index];
			assert.ok(textureDef, `${where}: index ${ours[field].index} names no texture`);
			const { bytes, mimeType } = image(textureDef.source);
			assert.equal(mimeType, 'image/png', `${where}: not a PNG`);
			assert.ok(Buffer.from(original).equals(bytes), `${where}: the image's bytes are not the original map's`);
			const sampler = json.samplers[textureDef.sampler];
			assert.equal(sampler.magFilter, NEAREST, `${where}: magFilter`);
			assert.equal(sampler.minFilter, NEAREST, `${where}: minFilter`);
			const wrap = field === 'chartMap' ? CLAMP_TO_EDGE : REPEAT;
			assert.equal(sampler.wrapS ?? REPEAT, wrap, `${where}: wrapS`);
			assert.equal(sampler.wrapT ?? REPEAT, wrap, `${where}: wrapT`);
		}
	}
	for (const name of required) assert.ok(seen.includes(name), `material "${name}" is missing from the output`);
	return { json, image };
}

/** Whether some link of the output does not name its original map (the failure the extension prevents). */
export function someLinkBroken(glb, asset) {
	const { json, image } = parseGLB(glb);
	for (const materialDef of json.materials) {
		const ours = materialDef.extras?.extrutool;
		if (!ours || !asset.linked[materialDef.name]) continue;
		for (const [field, original] of Object.entries(asset.linked[materialDef.name])) {
			const textureDef = json.textures?.[ours[field].index];
			if (!textureDef || textureDef.source === undefined) return true;
			if (!Buffer.from(original).equals(image(textureDef.source).bytes)) return true;
		}
	}
	return false;
}

/** A logger that keeps warnings for the test to look at and prints nothing. */
export class CapturingLogger extends Logger {
	constructor() {
		super(Logger.Verbosity.WARN);
		/** @type {string[]} */
		this.warnings = [];
	}
	warn(text) {
		this.warnings.push(text);
	}
	info() {}
	debug() {}
	error(text) {
		this.warnings.push(`error: ${text}`);
	}
}

/** A NodeIO as the CLI makes one (every extension), optionally set up by `setup`. */
export function makeIO(setup, dependencies = {}) {
	const io = new NodeIO().registerExtensions(ALL_EXTENSIONS).registerDependencies(dependencies);
	const logger = new CapturingLogger();
	io.setLogger(logger);
	return { io: setup ? setup(io) : io, logger };
}
