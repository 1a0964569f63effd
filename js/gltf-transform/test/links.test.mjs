// How the extension reads, repairs and writes the links: the read hook, digests, links an
// earlier tool broke, maps a user removed, separate .gltf files, and scripts that build the
// document themselves.

import assert from 'node:assert/strict';
import fs from 'node:fs/promises';
import os from 'node:os';
import path from 'node:path';
import zlib from 'node:zlib';
import { after, before, describe, test } from 'node:test';
import { Document, Logger, NodeIO } from '@gltf-transform/core';
import { prune, textureCompress } from '@gltf-transform/functions';
import sharp from 'sharp';
import { EXTRUTOOL_EXTENSION_NAME, Extrusion, ExtrutoolExtrusion, restoreExtrutoolMaps, withExtrutool } from '../src/index.mjs';
import { texelDigest } from '../src/texels.mjs';
import {
	CapturingLogger,
	OUR_NAME,
	assertMapsKept,
	chunk,
	digestRGBA8,
	encodePNG,
	makeAsset,
	makeIO,
	packGLB,
	parseGLB,
	pattern,
	someLinkBroken,
} from './helpers.mjs';

let asset;
let folder;

before(async () => {
	asset = await makeAsset();
	folder = await fs.mkdtemp(path.join(os.tmpdir(), 'extrutool-gltf-transform-'));
});

after(async () => {
	if (folder) await fs.rm(folder, { recursive: true, force: true });
});

async function through(glb, transforms = [], setup = withExtrutool) {
	const { io, logger } = makeIO(setup);
	const document = await io.readBinary(glb);
	await document.transform(...transforms);
	return { glb: await io.writeBinary(document), warnings: logger.warnings, document };
}

describe('reading', () => {
	test('the read hook starts the extension for extrutool assets and leaves the caller\'s JSON alone', async () => {
		const { io } = makeIO(withExtrutool);
		const jsonDoc = await io.binaryToJSON(asset.glb);
		const before = JSON.stringify(jsonDoc.json);
		const document = await io.readJSON(jsonDoc);
		assert.equal(JSON.stringify(jsonDoc.json), before);
		const extension = document.getRoot().listExtensionsUsed().find((e) => e.extensionName === OUR_NAME);
		assert.ok(extension instanceof ExtrutoolExtrusion);
		const charted = document.getRoot().listMaterials().find((m) => m.getName() === 'charted');
		const extrusion = charted.getExtension(OUR_NAME);
		assert.ok(extrusion instanceof Extrusion);
		assert.equal(extrusion.getExtrusionMap().getName(), 'charted map');
		assert.equal(extrusion.getExtrusionMapInfo().getTexCoord(), 1);
		assert.equal(extrusion.getChartMap().getName(), 'chart map');
		assert.equal(extrusion.getChartMapInfo().getTexCoord(), 1, 'the chart map is read in the extrusion\'s UV set');
		assert.equal(extrusion.getChartMapInfo().getWrapS(), 33071);
	});

	test('an asset without extrutool materials reads as it would without the extension', async () => {
		const document = new Document();
		document.createMaterial('plain').setExtras({ other: { index: 0 } });
		const { io } = makeIO(withExtrutool);
		const read = await io.readJSON(await io.writeJSON(document));
		assert.deepEqual(read.getRoot().listExtensionsUsed(), []);
	});

	test('withExtrutool twice wraps once', async () => {
		const { io, logger } = makeIO((io) => withExtrutool(withExtrutool(io)));
		const document = await io.readBinary(asset.glb);
		await document.transform(textureCompress({ encoder: sharp, targetFormat: 'webp' }));
		assertMapsKept(await io.writeBinary(document), asset);
		assert.equal(logger.warnings.filter((w) => w.includes('lossless')).length, 4, 'one warning per map, not two');
	});

	test('an IO from another copy of glTF Transform is refused, saying why', () => {
		const foreign = { registerExtensions() {}, readJSON() {}, writeJSON() {} };
		assert.throws(() => withExtrutool(foreign), /the IO does not come from the copy of @gltf-transform\/core this package loads/);
	});

	test('the digest of the texels matches extrutool\'s, whatever PNG filter encoded them', async () => {
		const pixels = pattern(5, 3, 4, 7);
		const expected = digestRGBA8(5, 3, pixels);
		for (const filter of [0, 1, 2]) assert.equal(await texelDigest(encodePNG(5, 3, 4, pixels, filter)), expected);
		// RGB gets an opaque alpha, as extrutool's reader gives it.
		const rgb = pattern(4, 4, 3, 8);
		const rgba = new Uint8Array(4 * 4 * 4);
		for (let i = 0; i < 16; i++) rgba.set([...rgb.subarray(3 * i, 3 * i + 3), 255], 4 * i);
		assert.equal(await texelDigest(encodePNG(4, 4, 3, rgb)), digestRGBA8(4, 4, rgba));
		assert.equal(await texelDigest(new Uint8Array([1, 2, 3])), null);
	});

	test('inflating stops at the image\'s declared size: an IDAT that inflates to 256 MiB costs none of it', async () => {
		const pixels = pattern(4, 2, 4, 9);
		const raw = Buffer.alloc(2 * (4 * 4 + 1));
		for (let y = 0; y < 2; y++) Buffer.from(pixels.subarray(y * 16, (y + 1) * 16)).copy(raw, y * 17 + 1);
		const png = (data) => {
			const ihdr = Buffer.alloc(13);
			ihdr.writeUInt32BE(4, 0);
			ihdr.writeUInt32BE(2, 4);
			ihdr[8] = 8;
			ihdr[9] = 6;
			const signature = Buffer.from([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]);
			const idat = chunk('IDAT', zlib.deflateSync(data, { level: 9 }));
			return new Uint8Array(Buffer.concat([signature, chunk('IHDR', ihdr), idat, chunk('IEND', Buffer.alloc(0))]));
		};
		const bomb = png(Buffer.concat([raw, Buffer.alloc(256 << 20)]));
		assert.ok(bomb.byteLength < 1 << 20, 'a small file');
		const before = process.memoryUsage().arrayBuffers;
		assert.equal(await texelDigest(bomb), digestRGBA8(4, 2, pixels));
		assert.ok(process.memoryUsage().arrayBuffers - before < 64 << 20, 'the rest was never inflated into memory');
		assert.equal(await texelDigest(png(raw.subarray(0, raw.byteLength - 1))), null, 'too few bytes: not a map');
	});
});

describe('links an earlier tool broke', () => {
	test('a stale index is repaired by the map\'s digest, with a warning', async () => {
		const broken = (await through(asset.glb, [], null)).glb; // a copy without the extension
		assert.ok(someLinkBroken(broken, asset));
		const { glb, warnings } = await through(broken);
		assertMapsKept(glb, asset);
		assert.ok(warnings.some((w) => /extras\.extrutool\.extrusionMap\.index \d+ names .*; linked to the image "extrusion map", which has the map's digest/.test(w)), warnings.join('\n'));
		assert.ok(warnings.some((w) => /chartMap\.index \d+ names .*linked to the image "chart map"/.test(w)), warnings.join('\n'));
	});

	test('a map that is gone is reported, and the extras are written as they were', async () => {
		const pruned = (await through(asset.glb, [prune()], null)).glb; // prune without the extension
		const before = parseGLB(pruned).json.materials.map((m) => m.extras);
		const { glb, warnings } = await through(pruned);
		assert.deepEqual(parseGLB(glb).json.materials.map((m) => m.extras), before);
		const gone = warnings.filter((w) => /the (extrusion|chart) map is gone \(the asset was probably rewritten by a tool that does not know extrutool's extras\)/.test(w));
		// box and box twin, tile a and tile b, charted's two maps.
		assert.equal(gone.length, 6, warnings.join('\n'));
		assert.ok(!warnings.some((w) => w.includes('was removed')), 'one warning per link, not a second on write');
	});

	test('a link without a digest is trusted as it stands', async () => {
		const { json, bin } = parseGLB(asset.glb);
		const withoutDigests = structuredClone(asset);
		for (const m of json.materials) if (m.extras?.extrutool) delete m.extras.extrutool.extrusionMap.digest;
		for (const e of Object.values(withoutDigests.extras)) delete e.extrusionMap.digest;
		const { glb, warnings } = await through(packGLB(json, bin));
		assertMapsKept(glb, withoutDigests);
		assert.deepEqual(warnings, []);
	});
});

describe('writing', () => {
	test('a map the user unlinks leaves its extras as they were, silently', async () => {
		const { io, logger } = makeIO(withExtrutool);
		const document = await io.readBinary(asset.glb);
		const box = document.getRoot().listMaterials().find((m) => m.getName() === 'box');
		box.getExtension(OUR_NAME).setExtrusionMap(null);
		const { json } = parseGLB(await io.writeBinary(document));
		assert.deepEqual(json.materials.find((m) => m.name === 'box').extras.extrutool, asset.extras.box);
		assert.deepEqual(logger.warnings, []);
	});

	test('a map texture disposed by a step is reported on write', async () => {
		const { io, logger } = makeIO(withExtrutool);
		const document = await io.readBinary(asset.glb);
		const box = document.getRoot().listMaterials().find((m) => m.getName() === 'box');
		box.getExtension(OUR_NAME).getExtrusionMap().dispose();
		await io.writeBinary(document);
		assert.ok(logger.warnings.some((w) => /material "box": its extrusion map texture was removed/.test(w)), logger.warnings.join('\n'));
	});

	test('the document\'s own extras object is not changed by a write', async () => {
		const { io } = makeIO(withExtrutool);
		const document = await io.readBinary(asset.glb);
		const box = document.getRoot().listMaterials().find((m) => m.getName() === 'box');
		const before = JSON.stringify(box.getExtras());
		await io.writeBinary(document);
		assert.equal(JSON.stringify(box.getExtras()), before);
	});

	test('separate .gltf files: a compressed map is written back under its PNG name and bytes', async () => {
		const { io } = makeIO(withExtrutool);
		const gltfPath = path.join(folder, 'asset.gltf');
		await io.write(gltfPath, await io.readBinary(asset.glb));
		const document = await io.read(gltfPath);
		await document.transform(textureCompress({ encoder: sharp, targetFormat: 'webp' }));
		const outPath = path.join(folder, 'out', 'out.gltf');
		await fs.mkdir(path.dirname(outPath));
		await io.write(outPath, document);
		const json = JSON.parse(await fs.readFile(outPath, 'utf8'));
		const box = json.materials.find((m) => m.name === 'box');
		const imageDef = json.images[json.textures[box.extras.extrutool.extrusionMap.index].source];
		assert.equal(imageDef.mimeType, 'image/png');
		assert.match(imageDef.uri, /\.png$/);
		const bytes = await fs.readFile(path.join(path.dirname(outPath), decodeURIComponent(imageDef.uri)));
		assert.ok(bytes.equals(Buffer.from(asset.linked.box.extrusionMap)));
	});

	test('restoreExtrutoolMaps puts the maps back for an IO without withExtrutool', async () => {
		const reader = makeIO(withExtrutool).io;
		const document = await reader.readBinary(asset.glb);
		await document.transform(textureCompress({ encoder: sharp, targetFormat: 'webp' }));
		const logger = new CapturingLogger();
		document.setLogger(logger);
		// Registered only: its writes rewrite the links but would keep the WebP maps, and say so.
		const plain = new NodeIO().setLogger(logger).registerExtensions([ExtrutoolExtrusion]);
		await plain.writeBinary(document);
		assert.ok(logger.warnings.some((w) => /extrusion map was changed \(now image\/webp\)/.test(w)), logger.warnings.join('\n'));
		assert.equal(restoreExtrutoolMaps(document).length, 4);
		assertMapsKept(await plain.writeBinary(document), asset);
	});
});

describe('a document a script builds', () => {
	test('links made through the API are written as extras indices', async () => {
		const document = new Document().setLogger(new Logger(Logger.Verbosity.SILENT));
		document.createBuffer();
		const pixels = pattern(4, 4, 4, 3);
		const map = document.createTexture('made map').setImage(encodePNG(4, 4, 4, pixels)).setMimeType('image/png');
		const extension = document.createExtension(ExtrutoolExtrusion);
		const extrusion = extension.createExtrusion().setExtrusionMap(map);
		extrusion.getExtrusionMapInfo().setMagFilter(9728).setMinFilter(9728);
		const ours = { version: 1, extrusionMap: { index: -1, texCoord: 0, digest: digestRGBA8(4, 4, pixels) }, depth: 0.1 };
		document.createMaterial('made').setExtras({ extrutool: ours }).setExtension(EXTRUTOOL_EXTENSION_NAME, extrusion);
		const io = withExtrutool(new NodeIO());
		const { json, image } = parseGLB(await io.writeBinary(document));
		const link = json.materials[0].extras.extrutool.extrusionMap;
		assert.equal(link.index, 0);
		assert.ok(Buffer.from(image(json.textures[0].source).bytes).equals(Buffer.from(map.getImage())));
		assert.equal(json.extensionsUsed, undefined, 'plain glTF: no extensionsUsed at all');
	});
});
