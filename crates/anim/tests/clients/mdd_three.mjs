// Reads a psi animation.mdd with three.js's own MDDLoader (npm three) and compares its morph
// targets with EXPECTED.f32 (frames of little-endian f32 x y z). Prints JSON:
// { frames, vertices, times, mismatched }.
//
// usage: node mdd_three.mjs ANIMATION.mdd EXPECTED.f32   (PSI_NODE_MODULES: the node_modules)

import fs from 'fs';
import path from 'path';
import { pathToFileURL } from 'url';

const loader = path.join(process.env.PSI_NODE_MODULES, 'three/examples/jsm/loaders/MDDLoader.js');
const { MDDLoader } = await import(pathToFileURL(loader).href);

const [mdd_path, expected_path] = process.argv.slice(2);
const bytes = fs.readFileSync(mdd_path);
const result = new MDDLoader().parse(bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength));
const raw = fs.readFileSync(expected_path);
const expected = new Float32Array(raw.buffer.slice(raw.byteOffset, raw.byteOffset + raw.byteLength));
const n = result.morphTargets[0].count;
const mismatched = [];
result.morphTargets.forEach((target, k) => {
  for (let i = 0; i < 3 * n; i++) {
    if (target.array[i] !== expected[k * 3 * n + i]) {
      mismatched.push(k);
      break;
    }
  }
});
process.stdout.write(JSON.stringify({
  frames: result.morphTargets.length,
  vertices: n,
  times: Array.from(result.clip.tracks[0].times),
  mismatched,
}));
