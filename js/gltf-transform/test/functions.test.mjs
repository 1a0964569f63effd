// Every glTF Transform function extrutool's users run, through the script API: with the
// extension each keeps every map link (index, original PNG bytes, NEAREST sampler, extras);
// without it copy and prune break them, which is what shows the extension is what keeps them.

import assert from 'node:assert/strict';
import { before, describe, test } from 'node:test';
import {
	dedup,
	draco,
	flatten,
	join,
	meshopt,
	palette,
	prune,
	quantize,
	simplify,
	textureCompress,
	weld,
} from '@gltf-transform/functions';
import draco3d from 'draco3dgltf';
import { MeshoptEncoder, MeshoptSimplifier } from 'meshoptimizer';
import sharp from 'sharp';
import { ExtrutoolExtrusion, withExtrutool } from '../src/index.mjs';
import { assertMapsKept, makeAsset, makeIO, parseGLB, someLinkBroken } from './helpers.mjs';

let asset;
let dependencies;

before(async () => {
	asset = await makeAsset();
	const [decoder, encoder] = await Promise.all([draco3d.createDecoderModule(), draco3d.createEncoderModule(), MeshoptEncoder.ready]);
	dependencies = { 'draco3d.decoder': decoder, 'draco3d.encoder': encoder, 'meshopt.encoder': MeshoptEncoder };
});

/** Reads the asset, runs the transforms and writes GLB, through an IO set up by `setup`. */
async function roundTrip(transforms, setup = withExtrutool) {
	const { io, logger } = makeIO(setup, dependencies);
	const document = await io.readBinary(asset.glb);
	await document.transform(...transforms);
	return { glb: await io.writeBinary(document), warnings: logger.warnings };
}

const LOSSLESS_WARNING = /EXTRUTOOL_materials_extrusion: kept the (extrusion|chart) map of .* lossless/;

// name → transforms, and whether a map must have been put back (one warning per map texture).
const FUNCTIONS = {
	copy: { transforms: () => [] },
	dedup: { transforms: () => [dedup()] },
	prune: { transforms: () => [prune()], texCoordMay: true },
	weld: { transforms: () => [weld()] },
	join: { transforms: () => [join()] },
	flatten: { transforms: () => [flatten()] },
	quantize: { transforms: () => [quantize()] },
	meshopt: { transforms: () => [meshopt({ encoder: MeshoptEncoder })] },
	draco: { transforms: () => [draco()] },
	resize: { transforms: () => [textureCompress({ encoder: sharp, resize: [4, 4] })], restored: 4 },
	webp: { transforms: () => [textureCompress({ encoder: sharp, targetFormat: 'webp' })], restored: 4 },
	avif: { transforms: () => [textureCompress({ encoder: sharp, targetFormat: 'avif' })], restored: 4 },
	'png (palette quantized)': { transforms: () => [textureCompress({ encoder: sharp, targetFormat: 'png', quality: 10 })] },
	// What the CLI's optimize runs, with its texture step converting to WebP.
	'optimize pipeline': {
		transforms: () => [
			dedup(),
			palette({ min: 2 }),
			flatten(),
			join(),
			weld(),
			simplify({ simplifier: MeshoptSimplifier, ratio: 0.5, error: 0.001 }),
			prune(),
			textureCompress({ encoder: sharp, targetFormat: 'webp', resize: [8, 8] }),
			meshopt({ encoder: MeshoptEncoder }),
		],
		required: ['box', 'tile a', 'tile b', 'charted'],
		texCoordMay: true,
		restored: 4,
	},
};

describe('with the extension', () => {
	for (const [name, { transforms, texCoordMay, restored }] of Object.entries(FUNCTIONS)) {
		test(`${name} keeps every map link`, async () => {
			const { glb, warnings } = await roundTrip(transforms());
			assertMapsKept(glb, asset, { texCoordMay });
			const kept = warnings.filter((w) => LOSSLESS_WARNING.test(w));
			if (restored) assert.equal(kept.length, restored, `one warning per restored map:\n${warnings.join('\n')}`);
			else if (!name.startsWith('png')) assert.deepEqual(kept, [], 'no map needed putting back');
		});
	}

	test('the palette-quantized PNG re-encoding is put back too (bytes, not just format, are kept)', async () => {
		const { warnings } = await roundTrip(FUNCTIONS['png (palette quantized)'].transforms());
		assert.ok(warnings.some((w) => LOSSLESS_WARNING.test(w)), warnings.join('\n'));
	});

	test('texture compression still compresses the other textures', async () => {
		const { glb } = await roundTrip(FUNCTIONS.webp.transforms());
		const { json } = parseGLB(glb);
		const mimeTypes = json.images.map((image) => image.mimeType);
		assert.ok(mimeTypes.includes('image/webp'), mimeTypes.join());
		assert.ok(json.extensionsRequired.includes('EXT_texture_webp'));
	});

	test('dedup merges the twin materials and the merged one keeps its link', async () => {
		const { glb } = await roundTrip([dedup()]);
		const { json } = parseGLB(glb);
		const names = json.materials.map((m) => m.name);
		assert.equal(names.filter((n) => n === 'box' || n === 'box twin').length, 1, names.join());
		assertMapsKept(glb, asset);
	});

	test('the atlas tiles still share one map texture after dedup and join', async () => {
		const { glb } = await roundTrip([dedup(), flatten(), join()]);
		const { json } = parseGLB(glb);
		const tiles = json.materials.filter((m) => m.name.startsWith('tile '));
		assert.equal(tiles.length, 2);
		const [a, b] = tiles.map((m) => json.textures[m.extras.extrutool.extrusionMap.index].source);
		assert.equal(a, b, 'both tiles name one image');
		assert.deepEqual(
			tiles.map((m) => m.extras.extrutool.mapRegion),
			[asset.extras['tile a'].mapRegion, asset.extras['tile b'].mapRegion],
		);
	});

	test('palette keeps the link of the material it replaces with a renamed clone', async () => {
		// "charted" is the one material without colour textures, so palette({min: 1}) swaps it
		// for a clone named PaletteMaterial001 with a palette texture.
		const { glb } = await roundTrip([palette({ min: 1 })]);
		const { json, image } = parseGLB(glb);
		const names = json.materials.map((m) => m.name);
		assert.ok(!names.includes('charted') && names.some((n) => n.startsWith('PaletteMaterial')), names.join());
		const clone = json.materials.find((m) => m.name.startsWith('PaletteMaterial'));
		const ours = clone.extras.extrutool;
		assert.equal(ours.floor, true);
		for (const field of ['extrusionMap', 'chartMap']) {
			const bytes = image(json.textures[ours[field].index].source).bytes;
			assert.ok(Buffer.from(asset.linked.charted[field]).equals(bytes), field);
		}
	});

	test('prune keeps the UV set the map uses, renumbered with the link', async () => {
		const { glb } = await roundTrip([prune()]);
		const { io } = makeIO(null, dependencies);
		const document = await io.readBinary(glb);
		const material = document.getRoot().listMaterials().find((m) => m.getName() === 'charted');
		const primitive = document
			.getRoot()
			.listMeshes()
			.flatMap((mesh) => mesh.listPrimitives())
			.find((p) => p.getMaterial() === material);
		const texCoord = material.getExtras().extrutool.extrusionMap.texCoord;
		// The unused TEXCOORD_0 went; the atlas UVs are now set 0, and the link says so.
		assert.equal(texCoord, 0);
		assert.deepEqual(Array.from(primitive.getAttribute(`TEXCOORD_${texCoord}`).getArray()), asset.atlasUVs.map(Math.fround));
	});

	test('the fallback mark on the shape mask texture definition survives', async () => {
		for (const transforms of [[], [prune(), dedup()], FUNCTIONS.webp.transforms()]) {
			const { glb } = await roundTrip(transforms);
			const { json } = parseGLB(glb);
			const box = json.materials.find((m) => m.name === 'box');
			const maskDef = json.textures[box.pbrMetallicRoughness.baseColorTexture.index];
			assert.deepEqual(maskDef.extras, { extrutool: { fallback: true } });
			assert.equal(maskDef.name, 'shape mask');
			const plain = json.materials.find((m) => m.name === 'plain');
			assert.equal(json.textures[plain.pbrMetallicRoughness.baseColorTexture.index].extras, undefined);
		}
	});
});

describe('without the extension (control)', () => {
	test('copy leaves the links naming the wrong textures', async () => {
		const { glb } = await roundTrip([], null);
		assert.ok(someLinkBroken(glb, asset));
		assert.throws(() => assertMapsKept(glb, asset));
	});

	test('prune drops the maps', async () => {
		const { glb } = await roundTrip([prune()], null);
		const { json, image } = parseGLB(glb);
		const images = json.images.map((_, i) => Buffer.from(image(i).bytes));
		for (const links of Object.values(asset.linked)) {
			for (const original of Object.values(links)) {
				assert.ok(!images.some((bytes) => bytes.equals(original)), 'a map survived prune without the extension');
			}
		}
	});

	test('registering the extension alone does not start it on read: withExtrutool does', async () => {
		// glTF Transform's reader starts only extensions named in extensionsUsed, and extrutool's
		// assets name none.
		const { glb } = await roundTrip([], (io) => io.registerExtensions([ExtrutoolExtrusion]));
		assert.ok(someLinkBroken(glb, asset));
	});
});
