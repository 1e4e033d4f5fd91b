// Copies MediaPipe Pose's script, WebAssembly and model files from node_modules into
// dist/mediapipe, so the built page runs the pose model without downloading anything.
import { cpSync, existsSync, mkdirSync, readdirSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const root = join(dirname(fileURLToPath(import.meta.url)), '..');
const source = join(root, 'node_modules', '@mediapipe', 'pose');
const target = join(root, 'dist', 'mediapipe');
if (!existsSync(join(source, 'pose.js'))) {
  console.error(`copy-mediapipe: ${source}/pose.js not found; run npm ci first`);
  process.exit(1);
}
mkdirSync(target, { recursive: true });
let count = 0;
for (const name of readdirSync(source)) {
  if (/\.(js|wasm|data|tflite|binarypb)$/.test(name)) {
    cpSync(join(source, name), join(target, name));
    count += 1;
  }
}
console.log(`copy-mediapipe: ${count} files -> dist/mediapipe`);
