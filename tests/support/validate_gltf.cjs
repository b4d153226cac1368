// Validates glTF files with the Khronos glTF Validator (npm `gltf-validator`).
// Usage: node validate_gltf.cjs FILE...   (NODE_PATH must reach gltf-validator)
// Prints one JSON line per file: {file, errors, warnings, infos, messages};
// exits 1 if any file has an error.
const fs = require('fs');
const validator = require('gltf-validator');

async function main() {
  let failed = false;
  for (const file of process.argv.slice(2)) {
    const bytes = new Uint8Array(fs.readFileSync(file));
    const report = await validator.validateBytes(bytes, { uri: file, maxIssues: 50 });
    const issues = report.issues;
    const messages = issues.messages
      .filter((m) => m.severity === 0)
      .map((m) => `${m.code} ${m.pointer || ''}: ${m.message}`);
    console.log(JSON.stringify({
      file,
      errors: issues.numErrors,
      warnings: issues.numWarnings,
      infos: issues.numInfos,
      messages,
    }));
    if (issues.numErrors > 0) failed = true;
  }
  process.exit(failed ? 1 : 0);
}

main().catch((e) => { console.error(String(e)); process.exit(2); });
