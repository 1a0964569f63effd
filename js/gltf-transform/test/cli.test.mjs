// The real glTF Transform CLI, started as a user starts it, with the package's --config: copy and
// optimize (its whole pipeline: dedup, palette, flatten, join, weld, simplify, prune, KTX2
// textures through a stand-in for KTX-Software's `ktx`, which glTF Transform runs as a separate
// program, and meshopt) keep every map link. Each CLI start costs over a second, so the rest
// (draco, webp, ..., and the controls without the extension) go through the same library in
// functions.test.mjs.

import assert from 'node:assert/strict';
import { execFile } from 'node:child_process';
import fs from 'node:fs/promises';
import os from 'node:os';
import path from 'node:path';
import { after, before, test } from 'node:test';
import { fileURLToPath } from 'node:url';
import { promisify } from 'node:util';
import { createDefaultContainer, write } from 'ktx-parse';
import { assertMapsKept, makeAsset } from './helpers.mjs';

const run = promisify(execFile);
const here = path.dirname(fileURLToPath(import.meta.url));
const CONFIG = path.resolve(here, '..', 'gltf-transform.config.mjs');
// The CLI's program, as its package's "bin" runs it (the package exports only its library).
const CLI = path.join(path.dirname(fileURLToPath(import.meta.resolve('@gltf-transform/cli'))), '..', 'bin', 'cli.js');

// Stands in for KTX-Software's `ktx`: answers the CLI's version check, and "encodes" each texture
// as one small, valid KTX2 file, which is all this test needs (whether a map would have been
// encoded, and whether it is put back). A shell script, as the CLI starts it once per texture.
const FAKE_KTX = (template) => `#!/bin/sh
case "$1" in --version) echo "ktx version: v4.4.0"; exit 0;; esac
for last in "$@"; do :; done
cp ${JSON.stringify(template)} "$last"
`;

function ktx2Template() {
	const container = createDefaultContainer();
	container.pixelWidth = 4;
	container.pixelHeight = 4;
	container.levels = [{ levelData: new Uint8Array(64), uncompressedByteLength: 64 }];
	return write(container);
}

let asset;
let folder;
/** @type {Record<string, Promise<{glb: Uint8Array, stdout: string}>>} */
const runs = {};

before(async () => {
	asset = await makeAsset();
	folder = await fs.mkdtemp(path.join(os.tmpdir(), 'extrutool-gltf-transform-'));
	const input = path.join(folder, 'in.glb');
	await fs.writeFile(input, asset.glb);
	const bin = path.join(folder, 'bin');
	await fs.mkdir(bin);
	const template = path.join(folder, 'template.ktx2');
	await fs.writeFile(template, ktx2Template());
	await fs.writeFile(path.join(bin, 'ktx'), FAKE_KTX(template), { mode: 0o755 });
	const env = { ...process.env, NODE_ENV: 'test', PATH: `${bin}${path.delimiter}${process.env.PATH}` };
	const cli = (name, args) => {
		const output = path.join(folder, `${name}.glb`);
		// All at once: each CLI start takes a second or two, most of it loading its WASM modules.
		runs[name] = run(process.execPath, [CLI, args[0], input, output, ...args.slice(1)], { env }).then(
			async ({ stdout }) => ({ glb: new Uint8Array(await fs.readFile(output)), stdout }),
		);
	};
	cli('copy', ['copy', '--config', CONFIG]);
	cli('optimize-ktx2', ['optimize', '--texture-compress', 'ktx2', '--config', CONFIG]);
	// A rejection is reported by the test that awaits it.
	for (const promise of Object.values(runs)) promise.catch(() => {});
});

after(async () => {
	if (folder) await fs.rm(folder, { recursive: true, force: true });
});

test('copy --config keeps every map link', async () => {
	const { glb } = await runs.copy;
	assertMapsKept(glb, asset);
});

test('optimize --texture-compress ktx2 --config keeps the maps lossless PNGs and says so', async () => {
	const { glb, stdout } = await runs['optimize-ktx2'];
	const { json } = assertMapsKept(glb, asset, { required: ['box', 'tile a', 'tile b', 'charted'], texCoordMay: true });
	assert.ok(json.images.some((image) => image.mimeType === 'image/ktx2'), 'the other textures were encoded');
	assert.ok(json.extensionsRequired.includes('KHR_texture_basisu'));
	assert.ok(json.extensionsRequired.includes('EXT_meshopt_compression'));
	assert.match(stdout, /warn: EXTRUTOOL_materials_extrusion: kept the extrusion map of .* lossless/);
	assert.match(stdout, /warn: EXTRUTOOL_materials_extrusion: kept the chart map of material "charted" lossless/);
});
