// Khronos glTF validator over many files in one node process.
// usage: node validate.mjs FILE... ; prints one JSON line per file:
// {"file", "errors", "warnings", "infos", "messages": [...first issues...]}
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
const require = createRequire(import.meta.url);
const validator = require("gltf-validator");

for (const file of process.argv.slice(2)) {
  const data = new Uint8Array(readFileSync(file));
  try {
    const report = await validator.validateBytes(data, {
      uri: file,
      maxIssues: 50,
      externalResourceFunction: () => Promise.reject(new Error("external resources not allowed")),
    });
    const issues = report.issues;
    const messages = issues.messages
      .filter((m) => m.severity <= 1)
      .slice(0, 10)
      .map((m) => `${m.severity === 0 ? "E" : "W"} ${m.code} ${m.pointer || ""}: ${m.message}`);
    console.log(JSON.stringify({ file, errors: issues.numErrors, warnings: issues.numWarnings, infos: issues.numInfos, messages }));
  } catch (err) {
    console.log(JSON.stringify({ file, errors: 1, warnings: 0, infos: 0, messages: [String(err)] }));
  }
}
