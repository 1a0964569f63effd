// Runs the Khronos glTF-Validator (npm "gltf-validator") on files and prints one JSON report
// per line, in order. Usage: node gltf_validator.cjs ASSET.glb [MORE.glb ...]
// (extrutool validate runs it with NODE_PATH set to the node_modules holding the validator).
//
// Server mode, for a process that validates many assets (extrutool's WarmValidator):
// node gltf_validator.cjs --serve reads one request per line on stdin, either a JSON string (the
// file's path) or {"path": "...", "maxFileBytes": N} (N overrides EXTRUTOOL_MAX_FILE_BYTES for
// that request, so a caller whose limit changed need not restart node), and answers each, in
// order, with one JSON line: the report, or {"error": "..."} when the file cannot be read or
// validated. A bad request is answered, never fatal; the server ends when stdin closes.
const fs = require("fs");
const path = require("path");
const validator = require("gltf-validator");

// External resources resolve only inside the asset's own folder, as extrutool's readers do: no
// scheme (file:, http:, ...), no absolute path, nothing that leaves the folder by ".." or by a
// symbolic link, nothing larger than EXTRUTOOL_MAX_FILE_BYTES. A refused URI is reported by the
// validator as an I/O error of that resource; its bytes are never read.
const MAX_FILE_BYTES = Number(process.env.EXTRUTOOL_MAX_FILE_BYTES || 4096 * 1024 * 1024);

function confined(file, uri, maxFileBytes = MAX_FILE_BYTES) {
  if (/^[a-zA-Z][a-zA-Z0-9+.-]*:/.test(uri) || uri.startsWith("/") || uri.startsWith("\\")) {
    throw new Error(`refused: ${uri} is not a relative file path`);
  }
  const relative = decodeURIComponent(uri);
  if (relative.includes("\0")) {
    throw new Error(`refused: ${uri} holds a NUL character`);
  }
  const folder = fs.realpathSync(path.dirname(fs.realpathSync(file)));
  let resolved;
  try {
    resolved = fs.realpathSync(path.resolve(folder, relative));
  } catch (error) {
    throw new Error(`refused: ${uri.slice(0, 120)} cannot be resolved to a file beside the asset`);
  }
  if (!resolved.startsWith(folder + path.sep)) {
    throw new Error(`refused: ${uri} points outside the asset's folder`);
  }
  const stat = fs.statSync(resolved);
  if (!stat.isFile()) {
    // A FIFO or a device would block the read (or never end): only regular files are resources.
    throw new Error(`refused: ${uri} is not a regular file`);
  }
  if (stat.size > maxFileBytes) {
    throw new Error(`refused: ${uri} is larger than the limit`);
  }
  return resolved;
}

async function report(file, maxFileBytes = MAX_FILE_BYTES) {
  const data = new Uint8Array(fs.readFileSync(file));
  return validator.validateBytes(data, {
    uri: path.basename(file),
    maxIssues: 0,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        let resolved;
        try {
          resolved = confined(file, uri, maxFileBytes);
        } catch (error) {
          reject(error.message);
          return;
        }
        fs.readFile(resolved, (error, bytes) => (error ? reject(error.toString()) : resolve(new Uint8Array(bytes))));
      }),
  });
}

// The file and the byte limit a server request names; throws on a malformed request.
function parseRequest(line) {
  const request = JSON.parse(line);
  const { path: file, maxFileBytes = MAX_FILE_BYTES } = typeof request === "string" ? { path: request } : request || {};
  if (typeof file !== "string" || file === "") {
    throw new Error("a request is a path, or an object with a \"path\" string");
  }
  if (!Number.isSafeInteger(maxFileBytes) || maxFileBytes < 1) {
    throw new Error("maxFileBytes must be a positive integer");
  }
  return { file, maxFileBytes };
}

async function answer(line) {
  try {
    const { file, maxFileBytes } = parseRequest(line);
    return await report(file, maxFileBytes);
  } catch (error) {
    return { error: String(error && error.message !== undefined ? error.message : error) };
  }
}

function serve() {
  const lines = require("readline").createInterface({ input: process.stdin, crlfDelay: Infinity });
  // One request at a time, answered in the order asked: the caller pairs answers by position.
  let queue = Promise.resolve();
  lines.on("line", (line) => {
    if (line.trim()) {
      queue = queue.then(async () => process.stdout.write(JSON.stringify(await answer(line)) + "\n"));
    }
  });
}

const args = process.argv.slice(2);
if (args.length === 1 && args[0] === "--serve") {
  serve();
} else {
  (async () => {
    for (const file of args) {
      process.stdout.write(JSON.stringify(await report(file)) + "\n");
    }
  })().catch((error) => {
    process.stderr.write(String(error) + "\n");
    process.exit(1);
  });
}
