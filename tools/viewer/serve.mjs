// A static HTTP server for the walkthrough: `node tools/viewer/serve.mjs
// [PORT] [ROOT]` serves ROOT (default: the repository) on localhost and
// prints the viewer's address. screenshot.mjs starts the same server.
import fs from 'node:fs';
import http from 'node:http';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const kTypes = { '.html': 'text/html', '.js': 'text/javascript', '.mjs': 'text/javascript', '.json': 'application/json',
                 '.glb': 'model/gltf-binary', '.gltf': 'model/gltf+json', '.bin': 'application/octet-stream',
                 '.png': 'image/png' };

export const repositoryRoot = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');

/// Serves the files under `root` (nothing outside it) on 127.0.0.1:`port`
/// (0: any free port), and under each `folders` prefix ('/_model/') that
/// folder; resolves to the server once it listens.
export function serve(root, port = 0, folders = {}) {
  const server = http.createServer((req, res) => {
    const url = new URL(req.url, 'http://localhost');
    let base = root, rest = decodeURIComponent(url.pathname);
    for (const [prefix, folder] of Object.entries(folders))
      if (rest.startsWith(prefix)) [base, rest] = [folder, rest.slice(prefix.length - 1)];
    const file = path.resolve(base, '.' + rest);
    if (!file.startsWith(base + path.sep)) return res.writeHead(403).end();
    fs.readFile(file, (err, data) => {
      if (err) return res.writeHead(404).end(`${url.pathname}: not found`);
      res.writeHead(200, { 'Content-Type': kTypes[path.extname(file)] ?? 'application/octet-stream' }).end(data);
    });
  });
  return new Promise((resolve) => server.listen(port, '127.0.0.1', () => resolve(server)));
}

if (process.argv[1] === fileURLToPath(import.meta.url)) {
  const root = path.resolve(process.argv[3] ?? repositoryRoot);
  const server = await serve(root, Number(process.argv[2] ?? 8000));
  const { port } = server.address();
  console.log(`serving ${root} at http://127.0.0.1:${port}/`);
  console.log(`open http://127.0.0.1:${port}/tools/viewer/index.html?model=/PATH/TO/LIT.glb (a path under ${root})`);
}
