// Validate a .glb with the Khronos glTF validator (npm gltf-validator) and print its report as JSON.
// Usage: node tests/js/validate_gltf.mjs FILE.glb   (run from the repository, where node_modules is)
import { readFile } from 'node:fs/promises';
import { createRequire } from 'node:module';
import path from 'node:path';

const require = createRequire(path.join(process.cwd(), 'package.json'));
const validator = require('gltf-validator');
const file = process.argv[2];
const data = await readFile(file);
const report = await validator.validateBytes(new Uint8Array(data), {
  uri: path.basename(file),
  maxIssues: 1000,
  // A .glb from fapplayer has no external resources: asking for one is a failure.
  externalResourceFunction: (uri) => Promise.reject(new Error(`external resource ${uri}`)),
});
process.stdout.write(JSON.stringify(report));
