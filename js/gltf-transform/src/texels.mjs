// The identity extrutool gives its maps: a digest of an image's decoded texels and size, as
// extrutool/gltf/identity.py computes it ("sha256:" and the hex digest of the line
// "extrutool texels WxH rgba8\n" (rgba16 for 16-bit images) followed by the RGBA levels, row
// by row; grey is replicated to RGB, a missing alpha is opaque, 16-bit levels little-endian).
//
// Only PNG is decoded: the maps are lossless PNGs, so no other format can hold their texels.
// Web platform APIs only (DecompressionStream, crypto.subtle), so this works in Node.js and in
// browsers alike.

const PNG_SIGNATURE = [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a];
// Decoding is for checking links, not for arbitrary images: beyond this the digest is not
// computed (the link is trusted as it stands) rather than allocating gigabytes.
const MAX_TEXELS = 8192 * 8192;

/**
 * Whether `bytes` start with the PNG signature.
 * @param {Uint8Array | null} bytes
 * @returns {boolean}
 */
export function isPNG(bytes) {
	return !!bytes && bytes.byteLength >= 8 && PNG_SIGNATURE.every((value, i) => bytes[i] === value);
}

/**
 * extrutool's digest of a PNG image's texels, or null for an image this decoder does not read
 * (not a PNG, interlaced, a colour-keyed tRNS, grey below 8 bits, damaged, or very large).
 * @param {Uint8Array | null} bytes
 * @returns {Promise<string | null>}
 */
export async function texelDigest(bytes) {
	let decoded;
	try {
		decoded = await decodePNG(bytes);
	} catch {
		return null;
	}
	if (!decoded) return null;
	const { width, height, bits, levels } = decoded;
	const header = new TextEncoder().encode(`extrutool texels ${width}x${height} rgba${bits}\n`);
	const message = new Uint8Array(header.byteLength + levels.byteLength);
	message.set(header, 0);
	message.set(levels, header.byteLength);
	const hash = new Uint8Array(await crypto.subtle.digest('SHA-256', message));
	return `sha256:${Array.from(hash, (b) => b.toString(16).padStart(2, '0')).join('')}`;
}

/**
 * The RGBA levels of a PNG: 8-bit levels, or 16-bit ones as little-endian byte pairs.
 * @param {Uint8Array | null} bytes
 * @returns {Promise<{width: number, height: number, bits: 8 | 16, levels: Uint8Array} | null>}
 */
async function decodePNG(bytes) {
	if (!isPNG(bytes)) return null;
	const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
	/** @type {Uint8Array[]} */
	const idat = [];
	let header = null;
	let palette = null;
	let transparency = null;
	for (let offset = 8; offset + 8 <= bytes.byteLength; ) {
		const length = view.getUint32(offset);
		const type = String.fromCharCode(...bytes.subarray(offset + 4, offset + 8));
		const data = bytes.subarray(offset + 8, offset + 8 + length);
		if (data.byteLength !== length) return null;
		if (type === 'IHDR') {
			const ihdr = new DataView(data.buffer, data.byteOffset, data.byteLength);
			header = {
				width: ihdr.getUint32(0),
				height: ihdr.getUint32(4),
				depth: data[8],
				colorType: data[9],
				interlace: data[12],
			};
		} else if (type === 'PLTE') palette = data;
		else if (type === 'tRNS') transparency = data;
		else if (type === 'IDAT') idat.push(data);
		else if (type === 'IEND') break;
		offset += 12 + length;
	}
	if (!header || header.interlace !== 0 || !idat.length) return null;
	const { width, height, depth, colorType } = header;
	const channels = { 0: 1, 2: 3, 3: 1, 4: 2, 6: 4 }[colorType];
	if (!channels || !width || !height || width * height > MAX_TEXELS) return null;
	if (colorType === 3 ? ![1, 2, 4, 8].includes(depth) || !palette : depth !== 8 && depth !== 16) return null;
	// A colour key would need the decoder's choice of how to turn it into alpha; none is needed here.
	if (transparency && colorType !== 3) return null;

	const rowBytes = Math.ceil((width * channels * depth) / 8);
	const raw = await inflate(idat, height * (rowBytes + 1));
	if (!raw) return null;
	const filterStride = Math.max(1, (channels * depth) / 8);
	const rows = unfilter(raw, height, rowBytes, filterStride);
	if (!rows) return null;

	const bits = depth === 16 ? 16 : 8;
	if (colorType === 6 && depth === 8) return { width, height, bits, levels: rows }; // already RGBA8, row by row
	const bytesPerLevel = bits / 8;
	const levels = new Uint8Array(width * height * 4 * bytesPerLevel);
	if (colorType === 3) {
		for (let y = 0; y < height; y++) {
			const row = rows.subarray(y * rowBytes, (y + 1) * rowBytes);
			for (let x = 0; x < width; x++) {
				const index = paletteIndex(row, x, depth);
				if (3 * index + 2 >= palette.byteLength) return null;
				const out = (y * width + x) * 4;
				levels[out] = palette[3 * index];
				levels[out + 1] = palette[3 * index + 1];
				levels[out + 2] = palette[3 * index + 2];
				levels[out + 3] = transparency && index < transparency.byteLength ? transparency[index] : 255;
			}
		}
		return { width, height, bits, levels };
	}
	// Which source channel feeds R, G, B and A (-1: opaque).
	const sources = { 0: [0, 0, 0, -1], 2: [0, 1, 2, -1], 4: [0, 0, 0, 1], 6: [0, 1, 2, 3] }[colorType];
	const texels = width * height;
	for (let t = 0; t < texels; t++) {
		const y = Math.floor(t / width);
		const texel = y * rowBytes + (t - y * width) * channels * bytesPerLevel;
		for (let target = 0; target < 4; target++) {
			const out = (t * 4 + target) * bytesPerLevel;
			const source = sources[target];
			if (source < 0) levels.fill(255, out, out + bytesPerLevel);
			else if (bytesPerLevel === 1) levels[out] = rows[texel + source];
			else {
				// PNG's 16-bit levels are big-endian; the digest hashes them little-endian.
				levels[out] = rows[texel + 2 * source + 1];
				levels[out + 1] = rows[texel + 2 * source];
			}
		}
	}
	return { width, height, bits, levels };
}

/**
 * @param {Uint8Array} row
 * @param {number} x
 * @param {number} depth
 */
function paletteIndex(row, x, depth) {
	if (depth === 8) return row[x];
	const perByte = 8 / depth;
	const byte = row[Math.floor(x / perByte)];
	const shift = 8 - depth * ((x % perByte) + 1);
	return (byte >> shift) & ((1 << depth) - 1);
}

/**
 * The first `length` bytes of the zlib stream of the concatenated IDAT chunks, inflated; null
 * when the stream holds fewer or is damaged. Inflating stops there: a few bytes of IDAT that
 * would inflate to gigabytes cost no more than the image's declared size.
 * @param {Uint8Array[]} chunks
 * @param {number} length
 * @returns {Promise<Uint8Array | null>}
 */
async function inflate(chunks, length) {
	const reader = new Blob(chunks).stream().pipeThrough(new DecompressionStream('deflate')).getReader();
	const out = new Uint8Array(length);
	let filled = 0;
	try {
		while (filled < length) {
			const { done, value } = await reader.read();
			if (done) return null;
			const taken = Math.min(value.byteLength, length - filled);
			out.set(value.subarray(0, taken), filled);
			filled += taken;
		}
	} catch {
		return null; // not a zlib stream
	} finally {
		reader.cancel().catch(() => {});
	}
	return out;
}

/**
 * Undoes PNG's per-row filters; returns the rows without their filter bytes.
 * @param {Uint8Array} raw
 * @param {number} height
 * @param {number} rowBytes
 * @param {number} stride bytes per texel for the filters (at least 1)
 * @returns {Uint8Array | null}
 */
function unfilter(raw, height, rowBytes, stride) {
	const out = new Uint8Array(height * rowBytes);
	for (let y = 0; y < height; y++) {
		const filter = raw[y * (rowBytes + 1)];
		const src = y * (rowBytes + 1) + 1;
		const row = y * rowBytes;
		const up = row - rowBytes; // the row above; out of use on row 0, where it counts as zeros
		const first = y === 0;
		switch (filter) {
			case 0:
				out.set(raw.subarray(src, src + rowBytes), row);
				break;
			case 1:
				for (let i = 0; i < rowBytes; i++) out[row + i] = raw[src + i] + (i >= stride ? out[row + i - stride] : 0);
				break;
			case 2:
				if (first) out.set(raw.subarray(src, src + rowBytes), row);
				else for (let i = 0; i < rowBytes; i++) out[row + i] = raw[src + i] + out[up + i];
				break;
			case 3:
				for (let i = 0; i < rowBytes; i++) {
					const a = i >= stride ? out[row + i - stride] : 0;
					const b = first ? 0 : out[up + i];
					out[row + i] = raw[src + i] + ((a + b) >> 1);
				}
				break;
			case 4:
				for (let i = 0; i < rowBytes; i++) {
					const a = i >= stride ? out[row + i - stride] : 0;
					const b = first ? 0 : out[up + i];
					const c = first || i < stride ? 0 : out[up + i - stride];
					const p = a + b - c;
					const pa = Math.abs(p - a);
					const pb = Math.abs(p - b);
					const pc = Math.abs(p - c);
					out[row + i] = raw[src + i] + (pa <= pb && pa <= pc ? a : pb <= pc ? b : c);
				}
				break;
			default:
				return null;
		}
	}
	return out;
}
