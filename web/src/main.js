// The Inspire web UI: query in, suggestion cards streamed in model by model, a mock-up built
// from the suggestions, exported to the artist's modeling package.
// File names, class names, library names and server messages come from files anyone may have
// made: they go into the page as text (textContent, el()), never as markup (innerHTML).
import * as THREE from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { api, ApiError, SERVER_GONE, NO_TOKEN, decodeMesh, subGeometry } from './api.js';
import { Viewer, Thumbnailer } from './viewer.js';

const $ = (sel) => document.querySelector(sel);
// An element with attributes and children (strings become text nodes, never markup).
function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === 'dataset') Object.assign(e.dataset, v);
    else if (k in e) e[k] = v;
    else e.setAttribute(k, v);
  }
  e.append(...children.map((c) => (c instanceof Node ? c : String(c))));
  return e;
}
const viewer = new Viewer($('#viewport'));
const thumbs = new Thumbnailer();

const app = {
  sid: null,
  state: null,
  libraries: [],
  selectedLibs: new Set(),
  mode: 'merged',
  cards: new Map(),        // key -> { s, el }
  order: [],               // keys in display order
  stream: null,
  batch: { running: false, done: 0, models: 0, count: 0, modelsPerPage: 12, seen: 0, finished: 0 },
  sources: new Map(),      // "lib|model" -> Promise<BufferGeometry>, models of this batch's cards
  oldSources: new Map(),   // the same for the previous batch (reused when a model comes again)
  queryVersion: -1,
  partSeq: new Map(),
  watch: { enabled: false, files: new Map() },
  exports: [],
  errors: [],
};

// ---------------------------------------------------------------- errors and status
function showError(msg) {
  app.errors.push(msg);
  $('#banner-text').textContent = msg;
  $('#banner').hidden = false;
}
function clearError() { $('#banner').hidden = true; }
$('#banner-close').onclick = clearError;

async function guard(fn) {
  try { return await fn(); } catch (e) {
    showError(e instanceof ApiError ? e.message : `Unexpected error: ${e.message || e}`);
    console.error(e);
    return undefined;
  }
}

function setStatus() {
  const st = app.state;
  const q = st && st.query;
  $('#status').textContent = q ? `query: ${q.name} — ${q.faces} faces · mock-up parts: ${st.parts.length}` +
    (st.follow ? ` · following ${st.follow} in the watched folder` : '') : 'no query yet';
}

function setProgress(text, frac) {
  $('#progress-text').textContent = text;
  $('#progress-bar').style.width = `${Math.round(Math.min(1, Math.max(0, frac)) * 100)}%`;
}

// Health check: a clear banner when the server goes away, gone again when it is back.
let serverGone = false;
setInterval(async () => {
  try {
    const r = await fetch('api/health', { cache: 'no-store' });
    if (r.status === 401) { if (!app.errors.includes(NO_TOKEN)) showError(NO_TOKEN); return; }
    if (!r.ok) throw new Error();
    if (serverGone) { serverGone = false; clearError(); }
  } catch (_) {
    if (!serverGone) { serverGone = true; showError(SERVER_GONE); }
  }
}, 3000);

// ---------------------------------------------------------------- state from the server
async function applyState(st) {
  app.state = st;
  if (st.query && st.query.version !== app.queryVersion) {
    app.queryVersion = st.query.version;
    const { buffer } = await api.bytes(`api/sessions/${app.sid}/query/mesh`);
    viewer.setQuery(decodeMesh(buffer));
    $('#drop-hint').hidden = true;
  }
  const ids = new Set(st.parts.map((p) => p.id));
  for (const id of [...viewer.parts.keys()]) if (!ids.has(id)) viewer.removePart(id);
  await Promise.all(st.parts.map(async (p) => {
    const have = viewer.parts.get(p.id);
    if (have && have.version === p.version) return;
    const seq = (app.partSeq.get(p.id) || 0) + 1;
    app.partSeq.set(p.id, seq);
    const { buffer, headers } = await api.bytes(`api/sessions/${app.sid}/parts/${p.id}/mesh`);
    if (app.partSeq.get(p.id) !== seq) return;
    viewer.setPart(p, decodeMesh(buffer));
    if (viewer.selected === p.id) $('#part-notes').textContent = headers.get('X-Part-Notes') || '';
  }));
  $('#btn-undo').disabled = !st.can_undo;
  $('#btn-redo').disabled = !st.can_redo;
  for (const b of document.querySelectorAll('[data-format]')) b.disabled = !st.query;
  $('#btn-new-batch').disabled = !st.query;
  for (const c of app.cards.values()) {
    const fb = (st.feedback[c.s.library]) || { more: [], fewer: [] };
    c.el.classList.toggle('fb-more', fb.more.includes(c.s.id));
    c.el.classList.toggle('fb-fewer', fb.fewer.includes(c.s.id));
    c.el.classList.toggle('added', st.parts.some((p) => p.library === c.s.library && p.suggestion === c.s.id));
  }
  showPartPanel(viewer.selected);
  setStatus();
}

// ---------------------------------------------------------------- query in
async function loadFile(file) {
  if (!file) return;
  clearError();
  setProgress(`Reading ${file.name}…`, 0);
  const st = await guard(() => api.upload(`api/sessions/${app.sid}/query?name=${encodeURIComponent(file.name)}`, file));
  if (!st) { setProgress('Could not load that file.', 0); return; }
  await guard(() => applyState(st));
  newBatch();
}

$('#file-input').addEventListener('change', (e) => { loadFile(e.target.files[0]); e.target.value = ''; });
const vp = $('#viewport');
vp.addEventListener('dragover', (e) => { e.preventDefault(); $('#drop-overlay').hidden = false; });
vp.addEventListener('dragleave', (e) => { if (e.target === vp || !vp.contains(e.relatedTarget)) $('#drop-overlay').hidden = true; });
vp.addEventListener('drop', (e) => {
  e.preventDefault();
  $('#drop-overlay').hidden = true;
  const f = e.dataTransfer.files && e.dataTransfer.files[0];
  if (f) loadFile(f);
});
window.addEventListener('dragover', (e) => e.preventDefault());
window.addEventListener('drop', (e) => e.preventDefault());

async function useLibraryModel(library, model) {
  clearError();
  const st = await guard(() => api.json('POST', `api/sessions/${app.sid}/query/library`, { library, model }));
  if (!st) return;
  await guard(() => applyState(st));
  switchTab('suggestions');
  newBatch();
}

async function followWatched(name) {
  const st = await guard(() => api.json('POST', `api/sessions/${app.sid}/query/watch`, { name }));
  if (!st) return;
  await guard(() => applyState(st));
  newBatch();
}

// ---------------------------------------------------------------- suggestions
function sourceGeometry(library, modelId) {
  const key = `${library}|${modelId}`;
  if (!app.sources.has(key) && app.oldSources.has(key)) {
    app.sources.set(key, app.oldSources.get(key));
    app.oldSources.delete(key);
  }
  if (!app.sources.has(key)) {
    const p = api.bytes(`api/libraries/${encodeURIComponent(library)}/models/${modelId}/mesh`).then(({ buffer }) => decodeMesh(buffer));
    p.catch(() => app.sources.delete(key));
    app.sources.set(key, p);
  }
  return app.sources.get(key);
}

// The cards go; the source models of the batch before them (not shown again since) are let go.
function clearCards() {
  app.cards.clear();
  app.order = [];
  $('#cards').replaceChildren();
  for (const p of app.oldSources.values()) p.then((g) => g.dispose()).catch(() => {});
  app.oldSources = app.sources;
  app.sources = new Map();
}

function container(library) {
  const cards = $('#cards');
  const side = app.mode === 'side' && app.selectedLibs.size > 1;
  cards.classList.toggle('side', side);
  if (!side) return cards;
  let col = cards.querySelector(`.libcol[data-lib="${CSS.escape(library)}"]`);
  if (!col) {
    col = document.createElement('div');
    col.className = 'libcol';
    col.dataset.lib = library;
    col.append(el('h4', {}, library));
    cards.appendChild(col);
  }
  return col;
}

function makeCard(s, before = null) {
  const el = document.createElement('div');
  el.className = 'card';
  el.dataset.key = s.key;
  el.dataset.modelRank = s.model_rank;
  // Static markup only; the names from the library go in as text below.
  el.innerHTML = `<canvas title="Add this part to the mock-up"></canvas>
    <div class="meta"><span><b class="num"></b> <span class="what"></span></span><span class="rank"></span></div>
    <div class="actions">
      <button class="btn add" title="Add to the mock-up (number key)">Add</button>
      <button class="btn more" title="More like this">More like this</button>
      <button class="btn fewer" title="Fewer like this">Fewer</button>
      <button class="btn discard" title="Discard: replace with a suggestion from the next lower-ranked model">✕</button>
    </div>`;
  el.querySelector('.what').textContent = `${s.library} · ${s.class} · ${s.model_name}`;
  el.querySelector('.rank').textContent = `model ${s.model_rank} · ${(s.share * 100).toFixed(0)}%`;
  el.querySelector('.rank').title = `model ${s.model_rank}: its source model's place among the library models retrieved ` +
    `for your shape; ${(s.share * 100).toFixed(0)}%: this part's share of that model's surface`;
  el.querySelector('canvas').onclick = () => addSuggestion(s);
  el.querySelector('.add').onclick = () => addSuggestion(s);
  el.querySelector('.more').onclick = () => feedback(s, 'more');
  el.querySelector('.fewer').onclick = () => feedback(s, 'fewer');
  el.querySelector('.discard').onclick = () => discard(s);
  const parent = before ? before.parentNode : container(s.library);
  parent.insertBefore(el, before);
  app.cards.set(s.key, { s, el });
  numberCards();
  sourceGeometry(s.library, s.model_id).then((g) => {
    thumbs.draw(el.querySelector('canvas'), g, subGeometry(g, s.faces));
    el.dataset.drawn = '1';
  }).catch((e) => showError(e.message));
  return el;
}

function numberCards() {
  let k = 0;
  for (const el of document.querySelectorAll('#cards .card')) {
    ++k;
    el.querySelector('.num').textContent = k <= 9 ? `[${k}]` : `#${k}`;
  }
}

function cardAt(n) {
  const el = document.querySelectorAll('#cards .card')[n];
  return el ? app.cards.get(el.dataset.key) : null;
}

function newBatch() {
  if (!app.state || !app.state.query) { showError('Load a query first: drop a mesh file or pick a library model.'); return; }
  if (app.stream) app.stream.close();
  clearCards();
  const libs = [...app.selectedLibs];
  if (!libs.length) { showError('Choose at least one library.'); return; }
  const b = app.batch;
  b.running = true; b.seen = 0; b.count = 0; b.finished = 0;
  b.libs = libs.length;
  setProgress('Analyzing the query…', 0.02);
  const lambda = (1 - Number($('#variety').value)).toFixed(2);
  const es = new EventSource(`api/sessions/${app.sid}/suggestions?libraries=${libs.map(encodeURIComponent).join(',')}&lambda=${lambda}`);
  app.stream = es;
  let gotDone = false;
  es.addEventListener('start', (e) => { const d = JSON.parse(e.data); b.modelsPerPage = d.models; });
  es.addEventListener('status', (e) => { const d = JSON.parse(e.data); setProgress(`${d.library}: ${d.message}…`, 0.05); });
  es.addEventListener('model', (e) => {
    const d = JSON.parse(e.data);
    b.seen++;
    if (d.suggestions.length) b.models = (b.models || 0) + 1;
    for (const s of d.suggestions) { makeCard(s); b.count++; }
    const giving = new Set([...app.cards.values()].map((c) => `${c.s.library}|${c.s.model_id}`)).size;
    setProgress(`${b.count} suggestions from ${giving} of ${b.modelsPerPage * b.libs} models (looked at ${b.seen})`, giving / (b.modelsPerPage * b.libs));
  });
  es.addEventListener('library-done', (e) => {
    const d = JSON.parse(e.data);
    b.finished++;
    // Put this library's cards in the page's ranked order.
    const col = app.mode === 'side' && app.selectedLibs.size > 1 ? container(d.library) : $('#cards');
    if (app.selectedLibs.size === 1 || app.mode === 'side')
      for (const id of d.ranked) { const c = app.cards.get(`${d.library}|${id}`); if (c) col.appendChild(c.el); }
    numberCards();
    if (!d.count) showError(`${d.library}: no suggestions — ${d.reason}`);
  });
  es.addEventListener('done', (e) => {
    const d = JSON.parse(e.data);
    gotDone = true;
    es.close();
    b.running = false;
    b.done++;
    // One merged list of several libraries: ranked together, interleaved by relevance.
    if (app.mode === 'merged' && app.selectedLibs.size > 1 && d.merged) {
      for (const m of d.merged) { const c = app.cards.get(`${m.library}|${m.id}`); if (c) $('#cards').appendChild(c.el); }
      numberCards();
    }
    setProgress(`${d.count} suggestions in ${d.seconds.toFixed(1)} s — batch ${d.batch}`, 1);
  });
  es.addEventListener('error', (e) => {
    if (e.data) { const d = JSON.parse(e.data); showError(`Suggestions failed: ${d.error}`); }
    else if (!gotDone) showError(serverGone ? SERVER_GONE : 'The suggestion stream was interrupted (the server may have stopped). Try New batch.');
    gotDone = true;
    es.close();
    b.running = false;
    setProgress('Stopped.', 0);
  });
}

async function addSuggestion(s) {
  const st = await guard(() => api.json('POST', `api/sessions/${app.sid}/parts`, { library: s.library, suggestion: s.id }));
  if (!st) return;
  await guard(() => applyState(st));
  viewer.select(st.part.id);
}

async function feedback(s, kind) {
  const st = await guard(() => api.json('POST', `api/sessions/${app.sid}/feedback`, { library: s.library, id: s.id, kind }));
  if (!st) return;
  await guard(() => applyState(st));
  newBatch();
}

async function discard(s) {
  const c = app.cards.get(s.key);
  if (!c) return;
  c.el.style.opacity = '0.4';
  const r = await guard(() => api.json('POST', `api/sessions/${app.sid}/suggestions/discard`, { library: s.library, id: s.id }));
  if (!r) { c.el.style.opacity = ''; return; }
  if (r.replacement && !app.cards.has(r.replacement.key)) makeCard(r.replacement, c.el);
  else setProgress('No further suggestion from lower-ranked models.', 1);
  c.el.remove();
  app.cards.delete(s.key);
  numberCards();
}

// ---------------------------------------------------------------- the selected part
function selectedPart() { return app.state && app.state.parts.find((p) => p.id === viewer.selected); }

function showPartPanel(id) {
  const p = app.state && app.state.parts.find((x) => x.id === id);
  $('#part-panel').hidden = !p;
  if (!p) return;
  $('#part-title').textContent = `Part ${p.id}: ${p.label}`;
  $('#part-placement').textContent = `placed by ${p.placement}`;
  $('#part-glue').checked = p.glue;
  $('#part-mirror').checked = p.mirror;
  $('#part-remesh').checked = p.remesh;
  for (const b of document.querySelectorAll('#part-panel .mode')) b.classList.toggle('active', b.dataset.mode === viewer.gizmo.mode);
}
viewer.onSelect = (id) => { $('#part-notes').textContent = ''; showPartPanel(id); };

async function patchPart(id, body) {
  const st = await guard(() => api.json('PATCH', `api/sessions/${app.sid}/parts/${id}`, body));
  if (st) await guard(() => applyState(st));
  return st;
}

viewer.onTransformEnd = (id, matrix) => patchPart(id, { transform: matrix.elements });

for (const [sel, key] of [['#part-glue', 'glue'], ['#part-mirror', 'mirror'], ['#part-remesh', 'remesh']])
  $(sel).addEventListener('change', (e) => { const p = selectedPart(); if (p) patchPart(p.id, { [key]: e.target.checked }); });

function toggle(key) { const p = selectedPart(); if (p) patchPart(p.id, { [key]: !p[key] }); }
function setMode(mode) { viewer.setMode(mode); showPartPanel(viewer.selected); }
for (const b of document.querySelectorAll('#part-panel .mode')) b.onclick = () => setMode(b.dataset.mode);

async function removeSelected() {
  const p = selectedPart();
  if (!p) return;
  const st = await guard(() => api.json('DELETE', `api/sessions/${app.sid}/parts/${p.id}`));
  if (st) await guard(() => applyState(st));
}
$('#part-remove').onclick = removeSelected;
$('#part-deselect').onclick = () => viewer.select(null);

async function undoRedo(op) {
  const st = await guard(() => api.json('POST', `api/sessions/${app.sid}/${op}`));
  if (st) await guard(() => applyState(st));
}
$('#btn-undo').onclick = () => undoRedo('undo');
$('#btn-redo').onclick = () => undoRedo('redo');
$('#btn-new-batch').onclick = () => newBatch();

// ---------------------------------------------------------------- export
async function exportAs(format) {
  const r = await guard(() => api.blob(`api/sessions/${app.sid}/export?format=${format}`));
  if (!r) return;
  const cd = r.headers.get('Content-Disposition') || '';
  const name = (cd.match(/filename="([^"]+)"/) || [])[1] || `mockup.${format}`;
  app.exports.push({ format, name, size: r.blob.size, buffer: await r.blob.arrayBuffer() });
  const a = document.createElement('a');
  a.href = URL.createObjectURL(r.blob);
  a.download = name;
  document.body.appendChild(a);
  a.click();
  setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
  setProgress(`Exported ${name} (${(r.blob.size / 1024).toFixed(0)} KB)`, 1);
}
for (const b of document.querySelectorAll('[data-format]')) b.onclick = () => exportAs(b.dataset.format);

// ---------------------------------------------------------------- library browser and tabs
function switchTab(name) {
  for (const t of document.querySelectorAll('.tab')) t.classList.toggle('active', t.dataset.tab === name);
  $('#tab-suggestions').hidden = name !== 'suggestions';
  $('#tab-library').hidden = name !== 'library';
}
for (const t of document.querySelectorAll('.tab')) t.onclick = () => switchTab(t.dataset.tab);

let libModels = [];
async function showLibrary(name) {
  const r = await guard(() => api.get(`api/libraries/${encodeURIComponent(name)}/models`));
  if (!r) return;
  libModels = r.models.map((m) => ({ ...m, library: name }));
  renderLibrary();
}
function renderLibrary() {
  const f = $('#lib-filter').value.toLowerCase();
  const ul = $('#lib-models');
  ul.replaceChildren();
  for (const m of libModels) {
    if (f && !`${m.class} ${m.name}`.toLowerCase().includes(f)) continue;
    const li = document.createElement('li');
    li.dataset.model = m.id;
    li.append(el('b', {}, m.class), ` ${m.name} `, el('span', {}, `${m.faces} faces`));
    li.title = 'Use this model as the query';
    li.onclick = () => useLibraryModel(m.library, m.id);
    ul.appendChild(li);
  }
}
$('#lib-filter').oninput = renderLibrary;
$('#lib-select').onchange = (e) => showLibrary(e.target.value);
$('#library-mode').onchange = (e) => { app.mode = e.target.value; if (app.state && app.state.query) newBatch(); };
$('#variety').onchange = () => { if (app.state && app.state.query) newBatch(); };

// ---------------------------------------------------------------- watched folder
async function initWatch() {
  const w = await api.get('api/watch');
  app.watch.enabled = w.enabled;
  if (!w.enabled) return;
  const sel = $('#watch-select');
  sel.hidden = false;
  const fill = (files) => {
    const cur = sel.value;
    sel.replaceChildren(el('option', { value: '' }, `Follow a file in ${w.folder}/…`),
      ...files.map((f) => el('option', { value: f.name }, f.name)));
    sel.value = files.some((f) => f.name === cur) ? cur : '';
  };
  fill(w.files);
  for (const f of w.files) app.watch.files.set(f.name, f.version);
  sel.onchange = () => { if (sel.value) followWatched(sel.value); };
  const es = new EventSource('api/watch/events');
  es.addEventListener('change', (e) => {
    const d = JSON.parse(e.data);
    fill(d.files);
    for (const f of d.files) {
      const old = app.watch.files.get(f.name);
      app.watch.files.set(f.name, f.version);
      if (app.state && app.state.follow === f.name && old !== undefined && old !== f.version) {
        setProgress(`${f.name} was saved: reloading…`, 0);
        followWatched(f.name);
      }
    }
  });
}

// ---------------------------------------------------------------- keyboard
document.addEventListener('keydown', (e) => {
  if (e.target.matches('input:not([type=checkbox]), select, textarea')) return;
  const k = e.key.toLowerCase();
  const ctrl = e.ctrlKey || e.metaKey;
  if (ctrl && k === 'z') { e.preventDefault(); undoRedo(e.shiftKey ? 'redo' : 'undo'); return; }
  if (ctrl && k === 'y') { e.preventDefault(); undoRedo('redo'); return; }
  if (ctrl && k === 'e') { e.preventDefault(); exportAs('glb'); return; }
  if (ctrl || e.altKey) return;
  if (k >= '1' && k <= '9') { const c = cardAt(Number(k) - 1); if (c) addSuggestion(c.s); return; }
  switch (k) {
    case 'o': $('#file-input').click(); break;
    case 'n': newBatch(); break;
    case 'w': setMode('translate'); break;
    case 'e': setMode('rotate'); break;
    case 'r': setMode('scale'); break;
    case 'g': toggle('glue'); break;
    case 'm': toggle('mirror'); break;
    case 'h': toggle('remesh'); break;
    case 'f': viewer.frameAll(); break;
    case 's': switchTab('suggestions'); break;
    case 'l': switchTab('library'); break;
    case 'delete': case 'backspace': removeSelected(); break;
    case 'escape': if (!$('#banner').hidden) clearError(); else viewer.select(null); break;
    default: return;
  }
  e.preventDefault();
});

// ---------------------------------------------------------------- start
// The server reads each library's local signatures in the background at start (pages are faster
// once it is done): "models, warming done/total" beside each library meanwhile.
function showWarmUp(libraries) {
  for (const l of libraries) {
    const el = document.querySelector(`[data-warm="${CSS.escape(l.name)}"]`);
    if (el) el.textContent = l.warm && l.warm.active ? `${l.models}, warming ${l.warm.done}/${l.warm.total}` : `${l.models}`;
  }
  if (!libraries.some((l) => l.warm && l.warm.active)) return;
  setTimeout(() => api.get('api/libraries').then((r) => showWarmUp(r.libraries)).catch(() => {}), 1000);
}

// A session opened from another client (the Blender add-on's "Open in browser": #session=<id>),
// else a new one.
async function openSession() {
  const m = /(?:^#|&)session=([0-9a-f]{32})(?:&|$)/.exec(window.location.hash);
  if (m) {
    try { return await api.get(`api/sessions/${m[1]}`); } catch (e) { if (!(e instanceof ApiError) || e.status !== 404) throw e; }
  }
  return api.json('POST', 'api/sessions');
}

async function start() {
  const st = await openSession();
  app.sid = st.session;
  const libs = await api.get('api/libraries');
  app.libraries = libs.libraries;
  const toggles = $('#library-toggles');
  for (const l of app.libraries) {
    app.selectedLibs.add(l.name);
    const lab = el('label', {}, el('input', { type: 'checkbox', checked: true, dataset: { lib: l.name } }),
      ` ${l.name} (`, el('span', { dataset: { warm: l.name } }, `${l.models}`), ')');
    lab.querySelector('input').onchange = (e) => { if (e.target.checked) app.selectedLibs.add(l.name); else app.selectedLibs.delete(l.name); };
    toggles.appendChild(lab);
    const o = document.createElement('option');
    o.value = o.textContent = l.name;
    $('#lib-select').appendChild(o);
  }
  if (app.libraries.length > 1) $('#library-mode').hidden = false;
  showWarmUp(app.libraries);
  if (app.libraries.length) await showLibrary(app.libraries[0].name);
  await applyState(st);
  await initWatch().catch(() => {});
}

start().catch((e) => showError(e instanceof ApiError ? e.message : `Could not start: ${e.message}`)).finally(() => { window.__inspire.ready = true; });

// Hooks for the end-to-end tests (tests/web) and for the curious.
window.__inspire = {
  ready: false,
  app, viewer,
  get state() { return app.state; },
  cardKeys: () => [...document.querySelectorAll('#cards .card')].map((e) => e.dataset.key),
  partScreen: (id) => viewer.screenPosition(id),
  // What the two WebGL renderers hold (geometries, textures) and the source models cached.
  memory: () => ({ viewer: { ...viewer.renderer.info.memory }, thumbs: { ...thumbs.renderer.info.memory },
    sources: app.sources.size + app.oldSources.size }),
  async parseGLB(buffer) {
    const gltf = await new GLTFLoader().parseAsync(buffer, '');
    let meshes = 0, triangles = 0;
    gltf.scene.traverse((o) => { if (o.isMesh) { meshes++; triangles += (o.geometry.index ? o.geometry.index.count : o.geometry.getAttribute('position').count) / 3; } });
    return { meshes, triangles, names: gltf.scene.children.map((c) => c.name) };
  },
  THREE,
};
