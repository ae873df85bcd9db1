// `inspire eval <kind> --report FILE.html` pages in real headless Chromium (Debian's, driven by
// playwright-core as in e2e.mjs): one page per eval kind, made from a small generated library,
// must render (charts as SVG, example pictures decoded), run no script, fetch nothing (every
// request but the page itself is refused and counted) and show no page error. Then the web
// UI's #session=<id> (the Blender add-on's "Open in browser") opens that session, not a new
// one (when the UI is built). Screenshots go to $INSPIRE_ARTIFACTS (default <build>/web-artifacts).
//
//   node tests/web/reports.mjs <build dir>
// Exit 0 = pass, 1 = fail, 77 = skipped (chromium or playwright-core missing).
import { spawn, execFileSync } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { pathToFileURL, fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const source = path.resolve(here, '..', '..');
const build = path.resolve(process.argv[2] || path.join(source, 'build'));
const exe = process.env.INSPIRE_EXE || path.join(build, 'inspire');
const webRoot = process.env.INSPIRE_WEB || path.join(build, 'web');
const artifacts = process.env.INSPIRE_ARTIFACTS || path.join(build, 'web-artifacts');
const chromiumPath = process.env.CHROMIUM || '/usr/bin/chromium';
const work = path.join(build, 'reports-test');
const playwrightEntry = path.join(source, 'web', 'node_modules', 'playwright-core', 'index.mjs');

function skip(why) { console.log(`SKIP: ${why}`); process.exit(77); }
if (!fs.existsSync(chromiumPath)) skip(`${chromiumPath} missing (apt-get install chromium)`);
if (!fs.existsSync(playwrightEntry)) skip('playwright-core missing (cd web && npm ci)');
const { chromium } = await import(pathToFileURL(playwrightEntry).href);

const t0 = Date.now();
const log = (m) => console.log(`[${((Date.now() - t0) / 1000).toFixed(1)}s] ${m}`);
function check(cond, what) { if (!cond) throw new Error(`check failed: ${what}`); log(`ok: ${what}`); }

fs.mkdirSync(artifacts, { recursive: true });
fs.mkdirSync(work, { recursive: true });
const models = path.join(work, 'models'), lib = path.join(work, 'reports.inspire');
if (!fs.existsSync(path.join(work, '.indexed'))) {
  log('generating and indexing the library');
  execFileSync(exe, ['generate-library', '--out', models, '--per-class', '2'], { stdio: 'ignore' });
  execFileSync(exe, ['index', models, '--library', lib, '--samples', '1500'], { stdio: 'ignore' });
  fs.writeFileSync(path.join(work, '.indexed'), 'ok\n');
}
const common = ['--library-data', models, '-q', '--samples', '1500'];
const kinds = {
  retrieval: [...common],
  segmentation: [...common, '--per-model', '--max-queries', '6'],
  suggestion: ['--library-data', models, '-q', '--library', lib, '--per-test', '--max-queries', '6'],
  correspondence: [...common, '--max-queries', '3'],
};
const pages = {};
for (const [kind, args] of Object.entries(kinds)) {
  const out = path.join(work, `${kind}.html`);
  fs.rmSync(out, { force: true });
  execFileSync(exe, ['eval', kind, ...args, '--report', out], { stdio: ['ignore', 'ignore', 'inherit'] });
  pages[kind] = out;
  log(`eval ${kind} --report ${out}`);
}

const browser = await chromium.launch({ executablePath: chromiumPath, args: ['--no-sandbox'] });
let failed = false;
let server = null;
try {
  const context = await browser.newContext({ viewport: { width: 1100, height: 1400 }, javaScriptEnabled: true });
  for (const [kind, file] of Object.entries(pages)) {
    const page = await context.newPage();
    const errors = [], fetched = [];
    page.on('pageerror', (e) => errors.push(String(e)));
    page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
    const self = pathToFileURL(file).href;
    await page.route('**/*', (route) => {
      const u = route.request().url();
      if (u === self || u.startsWith('data:')) return route.continue();
      fetched.push(u);
      return route.abort();
    });
    await page.goto(self);
    await page.waitForLoadState('load');
    const info = await page.evaluate(() => ({
      kind: document.body.dataset.kind,
      title: document.title,
      svgs: document.querySelectorAll('svg').length,
      bars: document.querySelectorAll('svg rect').length,
      curves: document.querySelectorAll('polyline.curve').length,
      imgs: [...document.images].map((i) => ({ ok: i.complete && i.naturalWidth > 0, data: i.src.startsWith('data:image/png') })),
      scripts: document.scripts.length,
      width: document.querySelector('svg') ? document.querySelector('svg').getBoundingClientRect().width : 0,
    }));
    await page.screenshot({ path: path.join(artifacts, `report-${kind}.png`), fullPage: true });
    check(info.kind === kind && info.title.includes(kind), `${kind}: the page says what it reports (${info.title})`);
    check(info.svgs >= 1 && info.bars >= 3 && info.width > 100, `${kind}: ${info.svgs} charts drawn (${info.bars} bars)`);
    if (kind === 'retrieval') check(info.curves === 2, 'retrieval: the precision-recall curves of D3 and D2');
    if (kind !== 'correspondence') check(info.imgs.length >= 2 && info.imgs.every((i) => i.ok && i.data), `${kind}: ${info.imgs.length} example pictures, embedded, all decoded`);
    check(info.scripts === 0, `${kind}: no script`);
    check(fetched.length === 0, `${kind}: nothing fetched from elsewhere (${fetched.join(', ')})`);
    check(errors.length === 0, `${kind}: no page error (${errors.join('; ')})`);
    await page.close();
  }

  // The web UI opens the session named in #session= (Blender's "Open in browser").
  if (fs.existsSync(path.join(webRoot, 'index.html'))) {
    server = spawn(exe, ['serve', '--library', lib, '--port', '0', '--web', webRoot, '--warm-up-mb', '0', '--quiet'],
      { stdio: ['ignore', 'pipe', 'inherit'] });
    const url = await new Promise((resolve, reject) => {
      let out = '';
      const timer = setTimeout(() => reject(new Error('server did not start in 60 s')), 60000);
      server.stdout.on('data', (d) => { out += d; const m = /open (http:\/\/\S+)/.exec(out); if (m) { clearTimeout(timer); resolve(m[1]); } });
    });
    const base = url.replace(/\?token=.*$/, ''), token = /token=(\w+)/.exec(url)[1];
    const auth = { Authorization: `Bearer ${token}` };
    const sid = (await (await fetch(`${base}api/sessions`, { method: 'POST', headers: auth })).json()).session;
    const obj = 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n';
    const up = await fetch(`${base}api/sessions/${sid}/query?name=from-blender.obj`, { method: 'POST', headers: auth, body: obj });
    check(up.ok, 'a session with a query made through the API');
    const page = await context.newPage();
    await page.goto(`${url}#session=${sid}`);
    await page.waitForFunction(() => window.__inspire && window.__inspire.ready, null, { timeout: 30000 });
    const st = await page.evaluate(() => ({ sid: window.__inspire.app.sid, q: window.__inspire.state && window.__inspire.state.query }));
    check(st.sid === sid && st.q && st.q.name === 'from-blender.obj', `#session=<id> opens that session (${st.sid})`);
    // The cards say what their figures are (a tooltip on "model N · P%").
    await page.click('#btn-new-batch');
    await page.waitForSelector('#cards .card .rank', { timeout: 120000 });
    const tip = await page.getAttribute('#cards .card .rank', 'title');
    check(/place among the library models retrieved/.test(tip) && /share of that model's surface/.test(tip), `card tooltip: "${tip}"`);
    await page.goto('about:blank');
    await page.goto(`${base}#session=${'0'.repeat(32)}`);
    await page.waitForFunction(() => window.__inspire && window.__inspire.ready, null, { timeout: 30000 });
    const fresh = await page.evaluate(() => window.__inspire.app.sid);
    check(fresh && fresh !== sid && !(await page.isVisible('#banner')), 'an unknown #session= gives a new session, no error');
  } else {
    log(`skipped the #session check: ${webRoot}/index.html missing (make web)`);
  }
} catch (e) {
  failed = true;
  console.error(e.stack || String(e));
} finally {
  await browser.close();
  if (server) server.kill('SIGTERM');
}
log(failed ? 'FAIL' : 'PASS');
process.exit(failed ? 1 : 0);
