// Validates a .glb with the Khronos glTF-Validator (npm gltf-validator) and prints its report
// as JSON: { issues: { numErrors, numWarnings, numInfos, numHints, messages }, info }.
//
// usage: node validate_gltf.cjs FILE.glb   (with NODE_PATH pointing at the node_modules)

const fs = require('fs');
const validator = require('gltf-validator');

const bytes = new Uint8Array(fs.readFileSync(process.argv[2]));
validator
  .validateBytes(bytes, { maxIssues: 0, writeTimestamp: false })
  .then((report) => {
    process.stdout.write(JSON.stringify(report));
  })
  .catch((error) => {
    console.error(`gltf-validator failed: ${error}`);
    process.exit(1);
  });
