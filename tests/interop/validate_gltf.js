// Validates a .gltf/.glb with the Khronos glTF-Validator, resolving external resources (.bin,
// PNGs) from the file's folder. Prints the JSON report; usage: node validate_gltf.js FILE.
const fs = require('fs');
const path = require('path');
const validator = require(process.env.GLTF_VALIDATOR || 'gltf-validator');
const file = process.argv[2];
const bytes = new Uint8Array(fs.readFileSync(file));
validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 0,
    externalResourceFunction: (uri) => new Promise((resolve, reject) => {
        fs.readFile(path.join(path.dirname(file), decodeURIComponent(uri)), (err, data) => {
            if (err) reject(err.toString()); else resolve(new Uint8Array(data));
        });
    }),
}).then((report) => {
    console.log(JSON.stringify(report, null, 1));
}, (err) => {
    console.error(err);
    process.exit(3);
});
