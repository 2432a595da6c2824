// Validates one glTF/GLB file with the Khronos glTF validator and prints the
// issue counts as JSON: {"errors":N,"warnings":N,"messages":[...]}.
// Exit code 0 when there are no errors.
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');
const file = process.argv[2];
const data = new Uint8Array(fs.readFileSync(file));
validator.validateBytes(data, { uri: path.basename(file) }).then((report) => {
  const msgs = report.issues.messages.filter((m) => m.severity <= 1)
    .map((m) => `${m.code} ${m.pointer || ''}: ${m.message}`);
  console.log(JSON.stringify({ errors: report.issues.numErrors, warnings: report.issues.numWarnings, messages: msgs }));
  process.exit(report.issues.numErrors === 0 ? 0 : 1);
}).catch((e) => { console.error(String(e)); process.exit(2); });
