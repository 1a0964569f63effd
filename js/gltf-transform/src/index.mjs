// glTF Transform support for extrutool's materials.
//
// extrutool writes plain glTF 2.0: each extruded material names its extrusion map (and its
// chart map) in `material.extras.extrutool`, by texture index. Only extras point at those
// textures, so glTF Transform, which rebuilds the texture list on every write, drops them or
// leaves the index naming another image. This extension turns the two links into graph
// references, so every function (copy, dedup, prune, join, ...) keeps the maps, and writes the
// new indices back into the extras. The written asset stays plain glTF with extras: the
// extension's name never reaches `extensionsUsed`.
//
// Four things glTF Transform's extension API does not do on its own, done here:
// - Reading: the reader only starts an extension named in the asset's `extensionsUsed`, and
//   extrutool's assets name none. `withExtrutool(io)` adds the name to a copy of the JSON
//   before reading, when some material carries extrutool's extras.
// - Link checks: after reading, each link is checked against the digest extrutool wrote of the
//   map's texels; an index an earlier tool (one without this extension) made stale is repaired
//   by finding the image with those texels, and a map that is gone is reported.
// - Losslessness: the maps hold distances, which resampling or lossy encoding corrupts, and the
//   texture functions (webp, avif, ktx2, resize, optimize) spare a texture only when the user
//   passes `--slots` or `--pattern` to exclude it (`isColor: false` just keeps it linear).
//   Each map's bytes as read are kept with its link; `withExtrutool(io)` puts them back before
//   every write where a function changed them, with one warning per map.
// - Fallback marks: extrutool marks its fallback textures (the shape mask and normal map that
//   plain viewers draw) in the texture definition's extras, which glTF Transform's model has no
//   place for; they are carried on the image and written back to its texture definitions.

import { Extension, ExtensionProperty, PlatformIO, PropertyType, TextureChannel, TextureInfo } from '@gltf-transform/core';
import { isPNG, texelDigest } from './texels.mjs';

/**
 * @typedef {import('@gltf-transform/core').Document} Document
 * @typedef {import('@gltf-transform/core').Material} Material
 * @typedef {import('@gltf-transform/core').Texture} Texture
 * @typedef {import('@gltf-transform/core').PlatformIO} PlatformIO
 * @typedef {import('@gltf-transform/core').JSONDocument} JSONDocument
 * @typedef {import('@gltf-transform/core').ReaderContext} ReaderContext
 * @typedef {import('@gltf-transform/core').WriterContext} WriterContext
 */

/** The extension's name inside glTF Transform; never written to an asset. */
export const EXTRUTOOL_EXTENSION_NAME = 'EXTRUTOOL_materials_extrusion';
/** The key of extrutool's object in `material.extras`. */
export const EXTRAS_KEY = 'extrutool';
/** Schema versions of `extras.extrutool` this extension knows (docs/format.md). */
const KNOWN_VERSIONS = [1, 2, 3];

const NEAREST = TextureInfo.MagFilter.NEAREST;
const REPEAT = TextureInfo.WrapMode.REPEAT;
const CLAMP_TO_EDGE = TextureInfo.WrapMode.CLAMP_TO_EDGE;
const { R, G, B, A } = TextureChannel;
// Every channel of both maps is data (shape, distance, gradient; chart number and distance).
const MAP_REF = { channels: R | G | B | A, isColor: false };
// Extensions a texture function adds for the formats it wrote; disposed when a restore leaves
// no texture in that format, as the functions themselves do.
const FORMAT_EXTENSIONS = {
	'image/webp': 'EXT_texture_webp',
	'image/avif': 'EXT_texture_avif',
	'image/ktx2': 'KHR_texture_basisu',
};

/**
 * The two maps a material links to. `field` is the key in `extras.extrutool`; the graph
 * attributes follow glTF Transform's convention (`<slot>` and `<slot>Info`), which prune's
 * UV-set bookkeeping and `listTextureInfo` rely on. Each map's wrap mode is the one extrutool
 * writes (docs/format.md), used when a link is repaired and its sampler is unknown.
 */
const MAPS = [
	{
		field: 'extrusionMap',
		label: 'extrusion map',
		slot: 'extrusionMapTexture',
		wrap: REPEAT,
		why: 'its texels are distances, which resampling or lossy compression would corrupt',
	},
	{
		field: 'chartMap',
		label: 'chart map',
		slot: 'chartMapTexture',
		wrap: CLAMP_TO_EDGE,
		why: 'its texels are chart numbers and distances, which resampling or lossy compression would corrupt',
	},
];

/**
 * @param {unknown} value
 * @returns {value is Record<string, any>}
 */
function isObject(value) {
	return typeof value === 'object' && value !== null && !Array.isArray(value);
}

/**
 * @param {Material} material
 * @returns {Record<string, any> | null} the material's `extras.extrutool`, if it is an object
 */
function extrutoolExtras(material) {
	const extras = material.getExtras();
	return isObject(extras) && isObject(extras[EXTRAS_KEY]) ? extras[EXTRAS_KEY] : null;
}

/** @param {Material} material */
function materialLabel(material) {
	return material.getName() ? `material "${material.getName()}"` : 'material (unnamed)';
}

/**
 * @param {Uint8Array | null} a
 * @param {Uint8Array | null} b
 */
function sameBytes(a, b) {
	if (a === b) return true;
	if (!a || !b || a.byteLength !== b.byteLength) return false;
	for (let i = 0; i < a.byteLength; i++) if (a[i] !== b[i]) return false;
	return true;
}

/**
 * An extrutool material's links to its maps, attached to the {@link Material} under
 * {@link EXTRUTOOL_EXTENSION_NAME}. Holds each map's texture (with the {@link TextureInfo} of
 * its UV set and sampler) and the image as it was when linked, which is what gets written.
 */
export class Extrusion extends ExtensionProperty {
	static EXTENSION_NAME = EXTRUTOOL_EXTENSION_NAME;

	init() {
		this.extensionName = EXTRUTOOL_EXTENSION_NAME;
		this.propertyType = 'Extrusion';
		this.parentTypes = [PropertyType.MATERIAL];
	}

	getDefaults() {
		return Object.assign(super.getDefaults(), {
			extrusionMapTexture: null,
			extrusionMapTextureInfo: new TextureInfo(this.graph, 'extrusionMapTextureInfo'),
			chartMapTexture: null,
			chartMapTextureInfo: new TextureInfo(this.graph, 'chartMapTextureInfo'),
			// The pinned originals (see setExtrusionMap). Typed arrays: copied with the property
			// and compared by content, so materials dedup merges still compare equal.
			extrusionMapImage: null,
			extrusionMapMimeType: '',
			extrusionMapURI: '',
			chartMapImage: null,
			chartMapMimeType: '',
			chartMapURI: '',
		});
	}

	/** @returns {Texture | null} the extrusion map (RGBA: shape, distance, gradient) */
	getExtrusionMap() {
		return this.getRef('extrusionMapTexture');
	}

	/** @returns {TextureInfo | null} the extrusion map's UV set and sampler */
	getExtrusionMapInfo() {
		return this.getRef('extrusionMapTexture') ? this.getRef('extrusionMapTextureInfo') : null;
	}

	/**
	 * Links the extrusion map, and pins its image as it is now: writing through
	 * {@link withExtrutool} puts these bytes back if a function changes them later. A script
	 * that replaces the map on purpose calls this again after `texture.setImage()`.
	 * @param {Texture | null} texture
	 */
	setExtrusionMap(texture) {
		return this._pin('extrusionMap', texture).setRef('extrusionMapTexture', texture, MAP_REF);
	}

	/** @returns {Texture | null} the chart map (RGBA8: chart number + 1 in R + 256 G, distance in B) */
	getChartMap() {
		return this.getRef('chartMapTexture');
	}

	/** @returns {TextureInfo | null} the chart map's sampler (its UV set is the extrusion map's) */
	getChartMapInfo() {
		return this.getRef('chartMapTexture') ? this.getRef('chartMapTextureInfo') : null;
	}

	/**
	 * Links the chart map and pins its image, as {@link Extrusion.setExtrusionMap} does.
	 * @param {Texture | null} texture
	 */
	setChartMap(texture) {
		return this._pin('chartMap', texture).setRef('chartMapTexture', texture, MAP_REF);
	}

	/**
	 * The image a map was pinned with: bytes, MIME type and URI.
	 * @param {'extrusionMap' | 'chartMap'} field
	 * @returns {{image: Uint8Array | null, mimeType: string, uri: string}}
	 */
	getPinnedImage(field) {
		return { image: this.get(`${field}Image`), mimeType: this.get(`${field}MimeType`), uri: this.get(`${field}URI`) };
	}

	/**
	 * @param {'extrusionMap' | 'chartMap'} field
	 * @param {Texture | null} texture
	 */
	_pin(field, texture) {
		this.set(`${field}Image`, texture ? texture.getImage() : null);
		this.set(`${field}MimeType`, texture ? texture.getMimeType() : '');
		return this.set(`${field}URI`, texture ? texture.getURI() : '');
	}
}

/**
 * A texture definition's own name and extras, which glTF Transform's model (one Texture per
 * image) drops: extrutool marks its fallback textures there (`extras.extrutool.fallback`).
 * Attached to the image's {@link Texture}; written back to every texture definition of it.
 */
export class TextureDefMark extends ExtensionProperty {
	static EXTENSION_NAME = EXTRUTOOL_EXTENSION_NAME;

	init() {
		this.extensionName = EXTRUTOOL_EXTENSION_NAME;
		this.propertyType = 'TextureDefMark';
		this.parentTypes = [PropertyType.TEXTURE];
	}

	getDefaults() {
		return Object.assign(super.getDefaults(), { defName: '', defExtras: {} });
	}

	/** @returns {string} the texture definition's name ('' for none) */
	getDefName() {
		return this.get('defName');
	}

	/** @param {string} name */
	setDefName(name) {
		return this.set('defName', name);
	}

	/** @returns {Record<string, any>} the texture definition's extras */
	getDefExtras() {
		return this.get('defExtras');
	}

	/** @param {Record<string, any>} extras */
	setDefExtras(extras) {
		return this.set('defExtras', extras);
	}
}

/**
 * glTF Transform extension for extrutool's materials. Register it with {@link withExtrutool},
 * which also makes the reader start it (see the module comment); registered alone it handles
 * documents that already have it (`document.createExtension(ExtrutoolExtrusion)`).
 */
export class ExtrutoolExtrusion extends Extension {
	static EXTENSION_NAME = EXTRUTOOL_EXTENSION_NAME;
	extensionName = EXTRUTOOL_EXTENSION_NAME;
	// After the writer has made the material definitions (index known) and before other
	// extensions' write() hooks look through the texture definitions.
	prewriteTypes = [PropertyType.MESH];

	/** @returns {Extrusion} a new, unattached set of map links */
	createExtrusion() {
		return new Extrusion(this.document.getGraph());
	}

	/** @returns {TextureDefMark} */
	createTextureDefMark() {
		return new TextureDefMark(this.document.getGraph());
	}

	/**
	 * @param {ReaderContext} context
	 * @hidden
	 */
	read(context) {
		const json = context.jsonDoc.json;
		const logger = this.document.getLogger();
		const textureDefs = json.textures || [];
		(json.materials || []).forEach((materialDef, materialIndex) => {
			const ours = isObject(materialDef.extras) ? materialDef.extras[EXTRAS_KEY] : undefined;
			if (!isObject(ours)) return;
			const material = context.materials[materialIndex];
			const label = materialLabel(material);
			if (!KNOWN_VERSIONS.includes(ours.version)) {
				logger.warn(
					`${EXTRUTOOL_EXTENSION_NAME}: ${label}: extras.extrutool version ${JSON.stringify(ours.version)} ` +
						`is not one this extension knows (${KNOWN_VERSIONS.join(', ')}); its extrusionMap and chartMap ` +
						'links are kept, any other texture it names is not',
				);
			}
			const extrusion = this.createExtrusion();
			for (const map of MAPS) {
				const link = ours[map.field];
				if (link === undefined) continue;
				const where = `${label}: extras.extrutool.${map.field}.index`;
				if (!isObject(link) || !Number.isInteger(link.index)) {
					logger.warn(`${EXTRUTOOL_EXTENSION_NAME}: ${where} is not an integer; that link is left as it is`);
					continue;
				}
				const textureDef = textureDefs[link.index];
				const texture = textureDef && textureDef.source !== undefined ? context.textures[textureDef.source] : null;
				if (!texture) {
					// With a digest, withExtrutool's check looks for the map among the images.
					if (typeof link.digest !== 'string') {
						logger.warn(
							`${EXTRUTOOL_EXTENSION_NAME}: ${where} ${link.index} names no texture with an image ` +
								`(the asset has ${textureDefs.length} textures); that link is left as it is`,
						);
					}
					continue;
				}
				if (map.field === 'extrusionMap') extrusion.setExtrusionMap(texture);
				else extrusion.setChartMap(texture);
				// The chart map has no UV set of its own: it is read in the extrusion's.
				const texCoord = mapTexCoord(ours, map.field);
				context.setTextureInfo(extrusion.getRef(`${map.slot}Info`), {
					index: link.index,
					...(Number.isInteger(texCoord) ? { texCoord } : {}),
				});
			}
			material.setExtension(EXTRUTOOL_EXTENSION_NAME, extrusion);
		});
		// Fallback marks. A texture definition without extrutool's extras needs nothing kept.
		for (const textureDef of textureDefs) {
			if (!isObject(textureDef.extras) || !isObject(textureDef.extras[EXTRAS_KEY])) continue;
			const texture = textureDef.source !== undefined ? context.textures[textureDef.source] : null;
			if (!texture || texture.getExtension(EXTRUTOOL_EXTENSION_NAME)) continue;
			const mark = this.createTextureDefMark().setDefExtras(structuredClone(textureDef.extras));
			if (typeof textureDef.name === 'string') mark.setDefName(textureDef.name);
			texture.setExtension(EXTRUTOOL_EXTENSION_NAME, mark);
		}
		return this;
	}

	/**
	 * Points each material's extras at the maps' new texture indices.
	 * @param {WriterContext} context
	 * @hidden
	 */
	prewrite(context) {
		const json = context.jsonDoc.json;
		const logger = this.document.getLogger();
		for (const material of this.document.getRoot().listMaterials()) {
			const extrusion = material.getExtension(EXTRUTOOL_EXTENSION_NAME);
			const ours = extrutoolExtras(material);
			if (!(extrusion instanceof Extrusion) || !ours) continue;
			const materialDef = json.materials[context.materialIndexMap.get(material)];
			// A copy: the definition's extras are the material's own object, which stays as it was.
			const extras = structuredClone(material.getExtras());
			const written = extras[EXTRAS_KEY];
			const label = materialLabel(material);
			for (const map of MAPS) {
				const link = written[map.field];
				const texture = extrusion.getRef(map.slot);
				if (!isObject(link)) continue;
				if (!texture) {
					// Unlinked on purpose (setExtrusionMap(null), or a map found gone on read): nothing to say.
					if (!extrusion.getPinnedImage(map.field).image) continue;
					logger.warn(
						`${EXTRUTOOL_EXTENSION_NAME}: ${label}: its ${map.label} texture was removed; ` +
							`extras.extrutool.${map.field}.index is written as it was (${link.index}) and no longer names it`,
					);
					continue;
				}
				const pinned = extrusion.getPinnedImage(map.field);
				if (pinned.image && !sameBytes(texture.getImage(), pinned.image)) {
					logger.warn(
						`${EXTRUTOOL_EXTENSION_NAME}: ${label}: its ${map.label} was changed (now ${texture.getMimeType()}) ` +
							'and is written so; extrutool cannot use a resampled or lossily encoded map. Write through ' +
							'withExtrutool(io) (or the CLI with its --config) to keep the original',
					);
				}
				const info = extrusion.getRef(`${map.slot}Info`);
				link.index = context.createTextureInfoDef(texture, info).index;
				// prune renumbers UV sets it finds unused; the chart map has none of its own.
				if (map.field === 'extrusionMap' && (link.texCoord ?? 0) !== info.getTexCoord()) {
					link.texCoord = info.getTexCoord();
				}
			}
			materialDef.extras = extras;
		}
		return this;
	}

	/**
	 * Writes the fallback marks, and keeps the extension's name out of the asset.
	 * @param {WriterContext} context
	 * @hidden
	 */
	write(context) {
		const json = context.jsonDoc.json;
		const textures = this.document.getRoot().listTextures();
		for (const textureDef of json.textures || []) {
			// EXT_texture_webp and the like move `source` into their own object in their write()
			// hooks, which may run before this one.
			const source =
				textureDef.source ?? Object.values(textureDef.extensions || {}).find((ext) => isObject(ext))?.source;
			const mark = source !== undefined ? textures[source]?.getExtension(EXTRUTOOL_EXTENSION_NAME) : null;
			if (!(mark instanceof TextureDefMark)) continue;
			if (mark.getDefName() && textureDef.name === undefined) textureDef.name = mark.getDefName();
			textureDef.extras = { ...(textureDef.extras || {}), ...structuredClone(mark.getDefExtras()) };
		}
		for (const key of ['extensionsUsed', 'extensionsRequired']) {
			if (Array.isArray(json[key])) json[key] = json[key].filter((name) => name !== EXTRUTOOL_EXTENSION_NAME);
		}
		return this;
	}
}

/**
 * Whether a glTF JSON has a material with extrutool's extras.
 * @param {Record<string, any>} json
 */
function hasExtrutoolMaterials(json) {
	return (json.materials || []).some((m) => isObject(m) && isObject(m.extras) && isObject(m.extras[EXTRAS_KEY]));
}

/**
 * The JSON document to read: `jsonDoc` itself, or, where it has extrutool materials, a shallow
 * copy whose `extensionsUsed` names this extension (the reader starts no other).
 * @param {JSONDocument} jsonDoc
 * @returns {JSONDocument}
 */
function declareExtension(jsonDoc) {
	const json = jsonDoc.json;
	const used = json.extensionsUsed || [];
	if (!hasExtrutoolMaterials(json) || used.includes(EXTRUTOOL_EXTENSION_NAME)) return jsonDoc;
	return { ...jsonDoc, json: { ...json, extensionsUsed: [...used, EXTRUTOOL_EXTENSION_NAME] } };
}

/**
 * The UV set a map is read in: the extrusion map's own, which the chart map shares.
 * @param {Record<string, any>} ours a material's `extras.extrutool`
 * @param {string} field
 * @returns {number | undefined}
 */
function mapTexCoord(ours, field) {
	const link = field === 'chartMap' ? ours.extrusionMap : ours[field];
	return isObject(link) && Number.isInteger(link.texCoord) ? link.texCoord : undefined;
}

/**
 * Checks each link against the map's digest (`extras.extrutool.<map>.digest`). A link an
 * earlier tool made stale (one that knew nothing of extrutool renumbered the textures) is
 * repaired by finding the image with the map's texels, with a warning; where no image has them
 * the map is gone: the link is dropped, with a warning, and the extras are written as they were
 * (extrutool's readers then refuse the material, saying why). Links without a digest are trusted.
 * @param {Document} document
 */
async function checkLinks(document) {
	const extension = document
		.getRoot()
		.listExtensionsUsed()
		.find((ext) => ext instanceof ExtrutoolExtrusion);
	if (!(extension instanceof ExtrutoolExtrusion)) return;
	const logger = document.getLogger();
	/** @type {Map<Texture, Promise<string | null>>} */
	const digests = new Map();
	const digestOf = (/** @type {Texture} */ texture) => {
		if (!digests.has(texture)) digests.set(texture, texelDigest(texture.getImage()));
		return /** @type {Promise<string | null>} */ (digests.get(texture));
	};
	const cause = "the asset was probably rewritten by a tool that does not know extrutool's extras";
	for (const material of document.getRoot().listMaterials()) {
		const ours = extrutoolExtras(material);
		if (!ours) continue;
		let extrusion = material.getExtension(EXTRUTOOL_EXTENSION_NAME);
		if (!(extrusion instanceof Extrusion)) {
			extrusion = extension.createExtrusion();
			material.setExtension(EXTRUTOOL_EXTENSION_NAME, extrusion);
		}
		for (const map of MAPS) {
			const link = ours[map.field];
			const expected = isObject(link) ? link.digest : undefined;
			if (typeof expected !== 'string') continue; // nothing says which image was meant
			const texture = extrusion.getRef(map.slot);
			if (texture) {
				const actual = await digestOf(texture);
				if (actual === expected) continue;
				if (actual === null && isPNG(texture.getImage())) continue; // a PNG this decoder cannot read: trusted
			}
			const where = `${materialLabel(material)}: extras.extrutool.${map.field}.index ${link.index}`;
			const there = texture ? 'names an image with other texels' : 'names no texture with an image';
			let found = null;
			for (const candidate of document.getRoot().listTextures()) {
				if (candidate !== texture && isPNG(candidate.getImage()) && (await digestOf(candidate)) === expected) {
					found = candidate;
					break;
				}
			}
			if (map.field === 'extrusionMap') extrusion.setExtrusionMap(found);
			else extrusion.setChartMap(found);
			if (!found) {
				logger.warn(
					`${EXTRUTOOL_EXTENSION_NAME}: ${where} ${there}, and no image has the map's digest: the ` +
						`${map.label} is gone (${cause}); its extras are written as they were. Apply the map again with extrutool`,
				);
				continue;
			}
			// The sampler read (if any) was the wrong texture's: extrutool samples its maps texel
			// for texel (docs/format.md).
			const texCoord = mapTexCoord(ours, map.field);
			extrusion
				.getRef(`${map.slot}Info`)
				.setTexCoord(texCoord ?? 0)
				.setMagFilter(NEAREST)
				.setMinFilter(NEAREST)
				.setWrapS(map.wrap)
				.setWrapT(map.wrap);
			logger.warn(
				`${EXTRUTOOL_EXTENSION_NAME}: ${where} ${there}; linked to the image ` +
					`${JSON.stringify(found.getName() || found.getURI())}, which has the map's digest, instead (${cause}); ` +
					'the link is written repaired',
			);
		}
	}
}

/**
 * Puts each map's pinned image back where a function changed it (resized, or re-encoded as
 * WebP, AVIF, KTX2 or a palette PNG), with one warning per map. Runs before every write of an
 * IO set up by {@link withExtrutool}; call it yourself before writing through another IO.
 * @param {Document} document
 * @returns {Texture[]} the textures put back
 */
export function restoreExtrutoolMaps(document) {
	const logger = document.getLogger();
	/** @type {Map<Texture, {map: typeof MAPS[number], materials: Material[], pinned: ReturnType<Extrusion['getPinnedImage']>}>} */
	const maps = new Map();
	for (const material of document.getRoot().listMaterials()) {
		const extrusion = material.getExtension(EXTRUTOOL_EXTENSION_NAME);
		if (!(extrusion instanceof Extrusion)) continue;
		for (const map of MAPS) {
			const texture = extrusion.getRef(map.slot);
			const pinned = extrusion.getPinnedImage(map.field);
			if (!texture || !pinned.image) continue;
			// One texture may be linked by several materials (atlas tiles): the first pin stands.
			if (!maps.has(texture)) maps.set(texture, { map, materials: [], pinned });
			maps.get(texture)?.materials.push(material);
		}
	}
	const restored = [];
	for (const [texture, { map, materials, pinned }] of maps) {
		if (sameBytes(texture.getImage(), pinned.image) && texture.getMimeType() === pinned.mimeType) continue;
		const was = describeImage(texture);
		texture.setImage(/** @type {Uint8Array} */ (pinned.image)).setMimeType(pinned.mimeType).setURI(pinned.uri);
		const now = describeImage(texture);
		const names = materials.map((m) => (m.getName() ? `"${m.getName()}"` : '(unnamed)'));
		const users = `${names.length > 1 ? 'materials' : 'material'} ${names.join(', ')}`;
		logger.warn(
			`${EXTRUTOOL_EXTENSION_NAME}: kept the ${map.label} of ${users} lossless, as it was read (${now}), ` +
				`instead of what a step made of it (${was}): ${map.why}`,
		);
		restored.push(texture);
	}
	if (restored.length) {
		const textures = document.getRoot().listTextures();
		for (const extension of document.getRoot().listExtensionsUsed()) {
			const formats = Object.entries(FORMAT_EXTENSIONS).filter(([, name]) => name === extension.extensionName);
			if (formats.length && !textures.some((t) => formats.some(([mimeType]) => t.getMimeType() === mimeType))) {
				extension.dispose();
			}
		}
	}
	return restored;
}

/**
 * "image/png 512x512, 168775 bytes" (without the size where it cannot be read).
 * @param {Texture} texture
 */
function describeImage(texture) {
	const image = /** @type {Uint8Array} */ (texture.getImage());
	const mimeType = texture.getMimeType();
	let size = null;
	try {
		size = texture.getSize();
	} catch {
		size = null;
	}
	return `${mimeType}${size ? ` ${size[0]}x${size[1]}` : ''}, ${image.byteLength} bytes`;
}

const WRAPPED = Symbol.for('@extrutool/gltf-transform:withExtrutool');

/**
 * Sets up a glTF Transform IO (NodeIO, WebIO, DenoIO) for extrutool's assets, in place:
 * registers {@link ExtrutoolExtrusion}; makes its reads start the extension for assets whose
 * materials carry `extras.extrutool` (and check each link against the map's digest); and makes
 * its writes first put back any map a function changed ({@link restoreExtrutoolMaps}).
 * Calling it again on the same IO does nothing.
 * @template {PlatformIO} T
 * @param {T} io
 * @returns {T} the same IO
 */
export function withExtrutool(io) {
	if (/** @type {any} */ (io)[WRAPPED]) return io;
	if (!(io instanceof PlatformIO)) {
		// Two copies of core would each keep their own class identities, and the functions'
		// `instanceof ExtensionProperty` checks (prune's among them) would miss the links.
		throw new Error(
			`${EXTRUTOOL_EXTENSION_NAME}: the IO does not come from the copy of @gltf-transform/core this ` +
				'package loads; run glTF Transform from the node_modules that @extrutool/gltf-transform ' +
				'resolves its dependencies from',
		);
	}
	io.registerExtensions([ExtrutoolExtrusion]);
	// read(), readBinary() and the CLI all come through readJSON; write(), writeBinary() through
	// writeJSON. Overriding the instance's own methods wraps all of them.
	const readJSON = io.readJSON.bind(io);
	const writeJSON = io.writeJSON.bind(io);
	io.readJSON = async (jsonDoc) => {
		const document = await readJSON(declareExtension(jsonDoc));
		await checkLinks(document);
		return document;
	};
	io.writeJSON = async (document, options) => {
		restoreExtrutoolMaps(document);
		return writeJSON(document, options);
	};
	Object.defineProperty(io, WRAPPED, { value: true });
	return io;
}
