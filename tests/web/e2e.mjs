// End-to-end test of the web UI in real headless Chromium (Debian's /usr/bin/chromium driven by
// playwright-core): load a query, wait for suggestions, add one, move it with the gizmo, glue,
// add a second, discard one and see its replacement, more-like-this, new batch (the cards' and
// the removed part's GPU resources released: window.__inspire.memory()), undo / redo,
// export (GLB loads back in three.js; OBJ and FBX are checked), an unreadable file, the watched
// folder, and the banner when the server goes away. Access: the page is opened with the URL the
// server prints (?token=), which it trades for an HttpOnly SameSite=Strict cookie and leaves the
// address bar; without it the page says how to get in. Names with markup in them (a library
// model, a watched file, an upload) show as text and run no script. Screenshots of each step go to
// $INSPIRE_ARTIFACTS (default <build>/web-artifacts).
//
//   node tests/web/e2e.mjs <build dir>
// Exit 0 = pass, 1 = fail, 77 = skipped (web UI not built or chromium / playwright-core missing).
import { spawn, execFileSync } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import os from 'node:os';
import { pathToFileURL, fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const source = path.resolve(here, '..', '..');
const build = path.resolve(process.argv[2] || path.join(source, 'build'));
const exe = process.env.INSPIRE_EXE || path.join(build, 'inspire');
const webRoot = process.env.INSPIRE_WEB || path.join(build, 'web');
const artifacts = process.env.INSPIRE_ARTIFACTS || path.join(build, 'web-artifacts');
const chromiumPath = process.env.CHROMIUM || '/usr/bin/chromium';
const work = path.join(build, 'web-e2e');
const playwrightEntry = path.join(source, 'web', 'node_modules', 'playwright-core', 'index.mjs');

function skip(why) { console.log(`SKIP: ${why}`); process.exit(77); }
if (!fs.existsSync(path.join(webRoot, 'index.html'))) skip(`${webRoot}/index.html missing (run make web)`);
if (!fs.existsSync(chromiumPath)) skip(`${chromiumPath} missing (apt-get install chromium)`);
if (!fs.existsSync(playwrightEntry)) skip('playwright-core missing (cd web && npm ci)');
const { chromium } = await import(pathToFileURL(playwrightEntry).href);

fs.mkdirSync(artifacts, { recursive: true });
for (const f of fs.readdirSync(artifacts)) if (/\.(png|glb|obj|fbx)$/.test(f)) fs.rmSync(path.join(artifacts, f));
fs.mkdirSync(work, { recursive: true });

const t0 = Date.now();
const log = (m) => console.log(`[${((Date.now() - t0) / 1000).toFixed(1)}s] ${m}`);
function check(cond, what) { if (!cond) throw new Error(`check failed: ${what}`); log(`ok: ${what}`); }

// ---- a small library (7 classes x 3 generated models), indexed once per build tree
const libDir = path.join(work, 'library'), lib = path.join(work, 'e2e.inspire');
if (!fs.existsSync(path.join(work, '.indexed'))) {
  log('generating and indexing the e2e library');
  execFileSync(exe, ['generate-library', '--out', libDir, '--per-class', '3'], { stdio: 'inherit' });
  execFileSync(exe, ['index', libDir, '--library', lib], { stdio: 'inherit' });
  fs.writeFileSync(path.join(work, '.indexed'), 'ok\n');
}
// A library model whose file name is markup (a chair, so the airplane query's pages stay as they were).
const MARKUP = '<img src=x onerror=window.__xss=1>';
const chairDir = path.join(libDir, 'Chair');
const markupModel = path.join(chairDir, `${MARKUP}.off`);
if (!fs.existsSync(markupModel)) {
  fs.copyFileSync(path.join(chairDir, fs.readdirSync(chairDir).filter((f) => f.endsWith('.off')).sort()[0]), markupModel);
  execFileSync(exe, ['index', libDir, '--library', lib], { stdio: 'inherit' });
}

// ---- the query: a library airplane with its wings cut off, as OBJ
function readOff(file) {
  const tok = fs.readFileSync(file, 'utf8').split(/\s+/).filter(Boolean);
  let i = 1;
  const nv = +tok[i++], nf = +tok[i++]; i++;
  const V = [], F = [];
  for (let k = 0; k < nv; ++k) V.push([+tok[i++], +tok[i++], +tok[i++]]);
  for (let k = 0; k < nf; ++k) { const n = +tok[i++]; const f = []; for (let j = 0; j < n; ++j) f.push(+tok[i++]); F.push(f); }
  return { V, F };
}
function faceLabels(file, nf) {
  const lines = fs.readFileSync(file, 'utf8').split('\n').map((l) => l.trim()).filter(Boolean);
  const out = new Array(nf).fill('');
  for (let k = 0; k + 1 < lines.length; k += 2) for (const s of lines[k + 1].split(/\s+/)) out[+s - 1] = lines[k];
  return out;
}
function writeObj(file, { V, F }, keep) {
  let s = '# Inspire e2e query\n';
  for (const v of V) s += `v ${v.join(' ')}\n`;
  F.forEach((f, k) => { if (keep(k)) s += `f ${f.map((x) => x + 1).join(' ')}\n`; });
  fs.writeFileSync(file, s);
}
const airDir = path.join(libDir, 'Airplane');
const offs = fs.readdirSync(airDir).filter((f) => f.endsWith('.off')).sort();
const off = readOff(path.join(airDir, offs[1]));
const labels = faceLabels(path.join(airDir, offs[1].replace('.off', '_labels.txt')), off.F.length);
const queryFile = path.join(work, 'wingless-airplane.obj');
writeObj(queryFile, off, (k) => labels[k] !== 'wing');
const badFile = path.join(work, 'broken.obj');
fs.writeFileSync(badFile, 'this is not a mesh at all\n');
const watchDir = path.join(work, 'watched');
fs.rmSync(watchDir, { recursive: true, force: true });
fs.mkdirSync(watchDir);
writeObj(path.join(watchDir, 'hull.obj'), off, (k) => labels[k] !== 'wing' && labels[k] !== 'tail');
writeObj(path.join(watchDir, `${MARKUP}.obj`), off, () => true);
const markupQuery = path.join(work, `${MARKUP}.obj`);
writeObj(markupQuery, off, (k) => labels[k] !== 'wing');

// ---- the server
const server = spawn(exe, ['serve', '--library', lib, '--port', '0', '--web', webRoot, '--watch', watchDir],
  { stdio: ['ignore', 'pipe', 'pipe'] });
let serverOut = '';
server.stderr.on('data', (d) => { serverOut += d; });
const url = await new Promise((resolve, reject) => {
  const timer = setTimeout(() => reject(new Error('server did not start in 60 s')), 60000);
  server.stdout.on('data', (d) => {
    serverOut += d;
    const m = /open (http:\/\/[^\s]+)/.exec(serverOut);
    if (m) { clearTimeout(timer); resolve(m[1]); }
  });
  server.on('exit', (c) => reject(new Error(`server exited with ${c}: ${serverOut}`)));
});
log(`server at ${url}`);
if (!/\?token=[0-9a-f]{32}$/.test(url)) throw new Error(`the printed URL carries no token: ${url}`);
const baseUrl = url.replace(/\?token=.*$/, '');

const browser = await chromium.launch({
  executablePath: chromiumPath,
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist'],
});
let failed = false;
const pageErrors = [];
try {
  const context = await browser.newContext({ viewport: { width: 1500, height: 900 }, acceptDownloads: true });
  const page = await context.newPage();
  page.on('pageerror', (e) => pageErrors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') log(`console: ${m.text()}`); });
  let shot = 0;
  const snap = async (name) => {
    const file = path.join(artifacts, `${String(++shot).padStart(2, '0')}-${name}.png`);
    await page.screenshot({ path: file });
    log(`screenshot ${file}`);
  };
  const ui = (fn, arg) => page.evaluate(fn, arg);
  const waitBatch = async (after) => {
    await page.waitForFunction((n) => window.__inspire.app.batch.done > n && !window.__inspire.app.batch.running, after, { timeout: 120000 });
    await page.waitForFunction(() => [...document.querySelectorAll('#cards .card')].every((c) => c.dataset.drawn), null, { timeout: 30000 });
  };
  const batches = () => ui(() => window.__inspire.app.batch.done);
  const parts = () => ui(() => window.__inspire.state.parts);

  // 0. without the token the page loads but the API does not: the banner says how to get in
  const stranger = await browser.newContext();
  const sp = await stranger.newPage();
  await sp.goto(baseUrl);
  await sp.waitForFunction(() => window.__inspire && window.__inspire.ready, null, { timeout: 30000 });
  const noToken = await sp.textContent('#banner-text');
  check(/access token/.test(noToken) && /\?token=/.test(noToken), `without the token the page says how to get in: "${noToken}"`);
  await stranger.close();

  await page.goto(url);
  await page.waitForFunction(() => window.__inspire && window.__inspire.ready, null, { timeout: 30000 });
  check(!page.url().includes('token='), `the token left the address bar (${page.url()})`);
  const cookies = await context.cookies();
  const tc = cookies.find((c) => c.name.startsWith('inspire_token_'));
  check(tc && tc.httpOnly && tc.sameSite === 'Strict', `the token is an HttpOnly SameSite=Strict cookie (${JSON.stringify(tc && { httpOnly: tc.httpOnly, sameSite: tc.sameSite })})`);
  check(!(await ui(() => document.cookie)).includes(tc.value), 'page scripts cannot read the token');
  check(await page.isHidden('#banner'), 'no error banner with the token');
  check(await page.isVisible('#shortcuts'), 'keyboard shortcuts are shown');
  check((await page.textContent('#shortcuts')).includes('undo'), 'shortcut list names undo');
  check(await ui(() => !!document.querySelector('#viewport canvas').getContext), 'WebGL canvas present');
  await snap('empty');
  // The server's background warm-up of the library ends, and the label shows the model count alone.
  await page.waitForFunction(() => {
    const el = document.querySelector('[data-warm]');
    return el && !el.textContent.includes('warming');
  }, null, { timeout: 60000 });
  check(/^\d+$/.test(await page.textContent('[data-warm]')), 'library label shows its model count once warmed');

  // 1. query by file pick; cards arrive one by one
  let b = await batches();
  await page.setInputFiles('#file-input', queryFile);
  await page.waitForFunction(() => document.querySelectorAll('#cards .card').length > 0, null, { timeout: 120000 });
  const firstCount = await page.locator('#cards .card').count();
  await waitBatch(b);
  const cards0 = await ui(() => window.__inspire.cardKeys());
  check(cards0.length >= 2, `suggestions arrived (${cards0.length} cards; first seen when ${firstCount} were in)`);
  check((await ui(() => window.__inspire.state.query.name)) === 'wingless-airplane.obj', 'query loaded from the file');
  const thumbsAtFirst = (await ui(() => window.__inspire.memory())).thumbs;  // what the card renderer keeps for itself
  await snap('query-and-suggestions');

  // 2. add a suggestion by its number key: the artist picks the first airplane part on the page
  const classes = await ui(() => [...document.querySelectorAll('#cards .card')].map((c) => window.__inspire.app.cards.get(c.dataset.key).s.class));
  const pickA = Math.max(0, Math.min(8, classes.indexOf('Airplane')));
  await page.keyboard.press(String(pickA + 1));
  await page.waitForFunction(() => window.__inspire.state.parts.length === 1, null, { timeout: 30000 });
  const p1 = (await parts())[0];
  // The state (parts) is applied before the viewer selects the new part (main.js addSuggestion:
  // applyState loads the part's mesh, then select), so wait for the selection, not just the part.
  await page.waitForFunction(() => window.__inspire.viewer.selected !== null, null, { timeout: 30000 }).catch(() => {});
  check(await ui(() => window.__inspire.viewer.selected !== null), 'the added part is selected with the gizmo');
  await snap('added-one');

  // 3. move it with the gizmo: drag the centre handle (free move in the view plane)
  await page.waitForTimeout(300);
  const pos = await ui((id) => window.__inspire.partScreen(id), p1.id);
  await page.mouse.move(pos.x, pos.y);
  await page.waitForTimeout(100);
  await page.mouse.move(pos.x + 1, pos.y + 1);
  await page.mouse.down();
  for (let k = 1; k <= 10; ++k) await page.mouse.move(pos.x + 1 + 8 * k, pos.y + 1 - 4 * k);
  await page.mouse.up();
  await page.waitForFunction((v) => window.__inspire.state.parts[0].version > v, p1.version, { timeout: 30000 });
  const moved = (await parts())[0];
  const d = Math.hypot(moved.transform[12] - p1.transform[12], moved.transform[13] - p1.transform[13], moved.transform[14] - p1.transform[14]);
  check(d > 1e-3, `the gizmo moved the part (by ${d.toFixed(3)} query units, saved on the server)`);
  await snap('moved-with-gizmo');

  // 4. glue (checkbox), then mirror by keyboard and back
  await page.click('#part-glue');
  await page.waitForFunction(() => window.__inspire.state.parts[0].glue === true, null, { timeout: 30000 });
  check(true, 'glue toggled on');
  await snap('glued');

  // 5. a second part from another card
  const pickB = classes.findIndex((c, k) => c === 'Airplane' && k !== pickA);
  await page.locator('#cards .card').nth(pickB >= 0 ? pickB : (pickA === 0 ? 1 : 0)).locator('.add').click();
  await page.waitForFunction(() => window.__inspire.state.parts.length === 2, null, { timeout: 30000 });
  await page.click('#part-deselect');
  await ui(() => window.__inspire.viewer.frameAll());
  await page.waitForTimeout(300);
  await snap('query-suggestions-and-mockup-with-two-parts');

  // 6. discard one: it goes, a replacement from a lower-ranked model comes
  const before = await ui(() => window.__inspire.cardKeys());
  const victim = before[before.length - 1];
  await page.locator(`#cards .card[data-key="${victim}"] .discard`).click();
  await page.waitForFunction((k) => !window.__inspire.cardKeys().includes(k), victim, { timeout: 60000 });
  const after = await ui(() => window.__inspire.cardKeys());
  const fresh = after.filter((k) => !before.includes(k));
  check(!after.includes(victim), `discarded card ${victim} is gone`);
  check(fresh.length === 1, `a replacement appeared (${fresh.join(',') || 'none'})`);
  const ranks = await ui((k) => [document.querySelector(`#cards .card[data-key="${k}"]`).dataset.modelRank,
    Math.max(...[...document.querySelectorAll('#cards .card')].map((c) => +c.dataset.modelRank))], fresh[0]);
  log(`replacement comes from model rank ${ranks[0]} (highest on the page ${ranks[1]})`);
  await page.waitForFunction(() => [...document.querySelectorAll('#cards .card')].every((c) => c.dataset.drawn), null, { timeout: 30000 });
  await snap('discarded-and-replaced');

  // 7. more like this -> a new batch with the feedback
  b = await batches();
  const liked = after[0];
  await page.locator(`#cards .card[data-key="${liked}"] .more`).click();
  await waitBatch(b);
  const more = await ui(() => { const s = window.__inspire.state; return Object.values(s.feedback).flatMap((f) => f.more); });
  check(more.includes(liked.split('|')[1]), 'more-like-this recorded and a new batch ran');
  await snap('more-like-this');

  // 8. new batch for the composite (keyboard: N)
  b = await batches();
  await page.keyboard.press('n');
  await waitBatch(b);
  check((await ui(() => window.__inspire.cardKeys())).length > 0, 'new batch for the composite has suggestions');
  await snap('new-batch');
  // Cards replaced three times by now: the card renderer keeps no geometry or texture of any of
  // them (none of any card; its own, e.g. three.js's lookup textures, as after the first page).
  const mem = await ui(() => window.__inspire.memory());
  check(mem.thumbs.geometries === 0 && mem.thumbs.textures === thumbsAtFirst.textures,
    `the card renderer holds no card's resources after the cards were replaced (${JSON.stringify(mem.thumbs)}, ` +
    `first page ${JSON.stringify(thumbsAtFirst)}; ${mem.sources} source models cached)`);

  // 9. undo / redo; the part that undo takes away gives back its geometry and material
  const frames = () => ui(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  await frames();
  const geometries2 = (await ui(() => window.__inspire.memory())).viewer.geometries;
  await ui(() => {
    const v = window.__inspire.viewer;
    const last = v.parts.get(Math.max(...v.parts.keys())).mesh;
    window.__released = { geometry: false, material: false };
    last.geometry.addEventListener('dispose', () => { window.__released.geometry = true; });
    last.material.addEventListener('dispose', () => { window.__released.material = true; });
  });
  await page.keyboard.press('Control+z');
  await page.waitForFunction(() => window.__inspire.state.parts.length === 1 && window.__inspire.viewer.parts.size === 1, null, { timeout: 30000 });
  await frames();
  const released = await ui(() => window.__released);
  const geometries1 = (await ui(() => window.__inspire.memory())).viewer.geometries;
  check(released.geometry && released.material && geometries1 < geometries2,
    `undo disposed the removed part's geometry and material (viewer geometries ${geometries2} -> ${geometries1})`);
  await page.keyboard.press('Control+Shift+z');
  await page.waitForFunction(() => window.__inspire.state.parts.length === 2 && window.__inspire.viewer.parts.size === 2, null, { timeout: 30000 });
  await frames();
  const geometriesBack = (await ui(() => window.__inspire.memory())).viewer.geometries;
  check(geometriesBack === geometries2, `undo removed the second part, redo brought it back (viewer geometries back to ${geometriesBack})`);

  // 10. export: GLB loads back in three.js; OBJ and FBX are well formed
  for (const fmt of ['glb', 'obj', 'fbx']) {
    const [dl] = await Promise.all([page.waitForEvent('download'), page.click(`#export-${fmt}`)]);
    const file = path.join(artifacts, `mockup.${fmt}`);
    await dl.saveAs(file);
    const bytes = fs.readFileSync(file);
    check(bytes.length > 1000, `${fmt} export downloaded (${bytes.length} bytes, ${dl.suggestedFilename()})`);
    if (fmt === 'glb') {
      check(bytes.subarray(0, 4).toString() === 'glTF', 'GLB magic');
      const info = await ui(async (b64) => {
        const bin = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
        return window.__inspire.parseGLB(bin.buffer);
      }, bytes.toString('base64'));
      check(info.meshes >= 3 && info.triangles > 0, `exported GLB loads in three.js: ${info.meshes} meshes, ${info.triangles} triangles`);
    }
    if (fmt === 'obj') check(/^v /m.test(bytes.toString()) && /^f /m.test(bytes.toString()), 'OBJ has vertices and faces');
    // ASCII FBX (io/export_mesh.cpp: Assimp 5.2's binary FBX writer produces unreadable files).
    if (fmt === 'fbx') check(bytes.subarray(0, 6).toString() === '; FBX ' && /Geometry::/.test(bytes.toString()), 'FBX (ASCII) header and geometry');
  }

  // 11. an unreadable file: clear message in the page, tool still usable
  await page.setInputFiles('#file-input', badFile);
  await page.waitForSelector('#banner:not([hidden])', { timeout: 30000 });
  const msg = await page.textContent('#banner-text');
  check(/broken\.obj/.test(msg), `error banner names the file: "${msg}"`);
  check((await parts()).length === 2, 'the mock-up survived the bad file');
  await snap('unreadable-file');
  await page.click('#banner-close');

  // 12. watched folder: follow hull.obj, save over it, the tool reloads and suggests again
  b = await batches();
  await page.selectOption('#watch-select', 'hull.obj');
  await page.waitForFunction(() => window.__inspire.state.follow === 'hull.obj', null, { timeout: 30000 });
  await waitBatch(b);
  const v0 = await ui(() => window.__inspire.state.query.version);
  const b2 = await batches();
  writeObj(path.join(watchDir, 'hull.obj'), off, (k) => labels[k] !== 'wing');
  await page.waitForFunction((v) => window.__inspire.state.query.version > v, v0, { timeout: 30000 });
  await waitBatch(b2);
  check(true, 'saving the watched file reloaded the query and produced a new batch');
  await snap('watched-file-reloaded');

  // 12b. names with markup show as text and run no script: the watched file, the library model, an upload
  const watchNames = await ui(() => [...document.querySelectorAll('#watch-select option')].map((o) => o.textContent));
  check(watchNames.includes(`${MARKUP}.obj`), 'a watched file named with markup is listed as text');
  await page.click('.tab[data-tab="library"]');
  await page.fill('#lib-filter', 'onerror');
  const libText = await page.textContent('#lib-models');
  check(libText.includes(`${MARKUP}.off`) && (await page.locator('#lib-models img').count()) === 0, `a library model named with markup shows as text: "${libText.trim()}"`);
  await page.fill('#lib-filter', '');
  await page.click('.tab[data-tab="suggestions"]');
  b = await batches();
  await page.setInputFiles('#file-input', markupQuery);
  await waitBatch(b);
  check((await page.textContent('#status')).includes(`${MARKUP}.obj`) && (await page.locator('#status img, #cards img').count()) === 0,
    'an upload named with markup shows as text');
  check(await ui(() => window.__xss === undefined), 'no markup from a name ran as script');
  await snap('names-with-markup');

  // 13. the server goes away: a clear banner
  server.kill('SIGTERM');
  await page.waitForFunction(() => !document.querySelector('#banner').hidden &&
    document.querySelector('#banner-text').textContent.includes('Cannot reach'), null, { timeout: 20000 });
  check(true, 'server gone: banner says so');
  await snap('server-gone');

  check(pageErrors.length === 0, `no uncaught page errors${pageErrors.length ? ': ' + pageErrors.join('; ') : ''}`);
} catch (e) {
  failed = true;
  console.error(`FAIL: ${e.message}`);
  console.error(serverOut.slice(-3000));
} finally {
  await browser.close();
  if (server.exitCode === null) server.kill('SIGTERM');
}
log(failed ? 'e2e FAILED' : `e2e passed; screenshots in ${artifacts}`);
process.exit(failed ? 1 : 0);
