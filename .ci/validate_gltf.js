// Validates glTF files with the Khronos glTF-Validator (the npm package `gltf-validator`, the
// official validator compiled to JavaScript): prints each file's counts and messages, fails on
// any error or warning. Usage: node validate_gltf.js FILE.glb...
// (NODE_PATH names the folder the package was installed into.)
const fs = require("fs");
const validator = require("gltf-validator");

(async () => {
  let failed = false;
  for (const file of process.argv.slice(2)) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)));
    const issues = report.issues;
    console.log(
      `${file}: ${issues.numErrors} errors, ${issues.numWarnings} warnings, ` +
        `${issues.numInfos} infos, ${issues.numHints} hints (glTF-Validator ${report.validatorVersion})`,
    );
    for (const m of issues.messages) {
      console.log(`  [${m.severity}] ${m.code} ${m.pointer || ""}: ${m.message}`);
    }
    if (issues.numErrors > 0 || issues.numWarnings > 0) failed = true;
  }
  process.exit(failed ? 1 : 0);
})();
