// Opens the walkthrough in headless Chromium and saves what it draws:
//   node tools/viewer/screenshot.mjs MODEL.glb OUT.png [WIDTH HEIGHT] [CAMERA.json]
// The repository is served over HTTP, with MODEL's and CAMERA's folders
// beside it. Waits for document.title to become 'ready' (the first frame is
// drawn); exits 1 with the page's error otherwise. WALK=KEY:MS holds a key
// (KeyW, ArrowLeft, ...) for MS milliseconds before the picture is taken.
// CHROMIUM overrides /usr/bin/chromium.
import path from 'node:path';
import { chromium } from 'playwright-core';
import { repositoryRoot, serve } from './serve.mjs';

const [model, out, width = '256', height = '256', camera] = process.argv.slice(2);
if (!model || !out) {
  console.error('usage: node screenshot.mjs MODEL.glb OUT.png [WIDTH HEIGHT] [CAMERA.json]');
  process.exit(2);
}
const folders = { '/_model/': path.dirname(path.resolve(model)) };
if (camera) folders['/_camera/'] = path.dirname(path.resolve(camera));
const served = (prefix, file) => prefix + encodeURIComponent(path.basename(file));

const server = await serve(repositoryRoot, 0, folders);
// Without the background-networking flags Chromium tries hosts this machine cannot reach.
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-gpu', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--disable-quic',
         '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
});
let status = 0;
try {
  const page = await browser.newPage({ viewport: { width: Number(width), height: Number(height) }, deviceScaleFactor: 1 });
  page.on('console', (m) => { if (m.type() === 'error') console.error(`page: ${m.text()}`); });
  page.on('pageerror', (e) => console.error(`page: ${e.message}`));
  let url = `http://127.0.0.1:${server.address().port}/tools/viewer/index.html?model=${served('/_model/', model)}`;
  if (camera) url += `&camera=${served('/_camera/', camera)}`;
  await page.goto(url);
  await page.waitForFunction(() => document.title === 'ready' || document.title.startsWith('error'), null, { timeout: 120000 });
  const title = await page.title();
  if (title !== 'ready') throw new Error(`the viewer says: ${title}`);
  await page.addStyleTag({ content: '#help { display: none; }' });  // the picture, without the key help
  if (process.env.WALK) {
    const [key, ms] = process.env.WALK.split(':');
    await page.keyboard.down(key);
    await page.waitForTimeout(Number(ms));
    await page.keyboard.up(key);
  }
  await page.evaluate(() => new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done))));
  await page.screenshot({ path: out });
  console.log(`wrote ${out}`);
} catch (e) {
  console.error(`screenshot: ${e.message}`);
  status = 1;
} finally {
  await browser.close();
  server.close();
}
process.exit(status);
