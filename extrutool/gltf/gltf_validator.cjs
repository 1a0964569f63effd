// Runs the Khronos glTF-Validator (npm "gltf-validator") on files and prints one JSON report
// per line, in order. Usage: node gltf_validator.cjs ASSET.glb [MORE.glb ...]
// (extrutool validate runs it with NODE_PATH set to the node_modules holding the validator).
const fs = require("fs");
const path = require("path");
const validator = require("gltf-validator");

// External resources resolve only inside the asset's own folder, as extrutool's readers do: no
// scheme (file:, http:, ...), no absolute path, nothing that leaves the folder by ".." or by a
// symbolic link, nothing larger than EXTRUTOOL_MAX_FILE_BYTES. A refused URI is reported by the
// validator as an I/O error of that resource; its bytes are never read.
const MAX_FILE_BYTES = Number(process.env.EXTRUTOOL_MAX_FILE_BYTES || 4096 * 1024 * 1024);

function confined(file, uri) {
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
  if (stat.size > MAX_FILE_BYTES) {
    throw new Error(`refused: ${uri} is larger than the limit`);
  }
  return resolved;
}

async function report(file) {
  const data = new Uint8Array(fs.readFileSync(file));
  return validator.validateBytes(data, {
    uri: path.basename(file),
    maxIssues: 0,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        let resolved;
        try {
          resolved = confined(file, uri);
        } catch (error) {
          reject(error.message);
          return;
        }
        fs.readFile(resolved, (error, bytes) => (error ? reject(error.toString()) : resolve(new Uint8Array(bytes))));
      }),
  });
}

(async () => {
  for (const file of process.argv.slice(2)) {
    process.stdout.write(JSON.stringify(await report(file)) + "\n");
  }
})().catch((error) => {
  process.stderr.write(String(error) + "\n");
  process.exit(1);
});
