#!/usr/bin/env node
// Validate glTF/GLB files with Khronos' glTF-Validator; print one JSON report per file.
//
//   node tools/node/validate.js FILE.glb [FILE.gltf ...]
//
// Prints a JSON array of the validator's reports (external buffers and images of a .gltf
// are loaded beside it, so they are validated too). Exit status: 0 when every file was
// read and validated (whatever the issues: the caller judges them), 1 when the
// validator could not validate a file, 2 on a usage error. Used by
// tests/integration/test_gltf.py; installed by `make validator` (npm ci here).
"use strict";

const fs = require("fs");
const path = require("path");
const validator = require("gltf-validator");

async function validate(file) {
  const full = path.resolve(file);
  return validator.validateBytes(new Uint8Array(fs.readFileSync(full)), {
    uri: path.basename(full),
    maxIssues: 0, // all of them
    writeTimestamp: false,
    externalResourceFunction: (uri) =>
      fs.promises.readFile(path.resolve(path.dirname(full), decodeURIComponent(uri))).then((data) => new Uint8Array(data)),
  });
}

async function main(files) {
  if (files.length === 0) {
    console.error("usage: node validate.js FILE.glb [FILE.gltf ...]");
    return 2;
  }
  const reports = [];
  for (const file of files) {
    try {
      reports.push(await validate(file));
    } catch (error) {
      console.error(`${file}: the validator could not validate it: ${error}`);
      return 1;
    }
  }
  console.log(JSON.stringify(reports, null, 1));
  return 0;
}

main(process.argv.slice(2)).then((code) => process.exit(code));
