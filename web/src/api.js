// The server's JSON API (src/server/server.h). Every failure becomes an ApiError whose
// message is fit for the error banner.
import * as THREE from 'three';

export class ApiError extends Error {
  constructor(message, status = 0) { super(message); this.status = status; }
}

export const SERVER_GONE = 'Cannot reach the Inspire server. Is `inspire serve` still running? Restart it and reload the page.';
// The API answers 401 until the page has the launch's token (the URL `inspire serve` prints
// carries it; the server trades it for an HttpOnly cookie that fetch and EventSource send).
export const NO_TOKEN = 'This page has no access token for the Inspire server (each launch makes a new one). ' +
  'Open the URL that `inspire serve` printed (it ends in ?token=...).';

async function request(method, url, { json, body, headers = {} } = {}) {
  let res;
  try {
    res = await fetch(url, {
      method,
      credentials: 'same-origin',
      headers: json !== undefined ? { 'Content-Type': 'application/json', ...headers } : headers,
      body: json !== undefined ? JSON.stringify(json) : body,
    });
  } catch (e) {
    throw new ApiError(SERVER_GONE, 0);
  }
  if (!res.ok) {
    let msg = `${res.status} ${res.statusText}`;
    try { const j = await res.json(); if (j.error) msg = j.error; } catch (_) { /* not JSON */ }
    if (res.status === 401) msg = NO_TOKEN;
    throw new ApiError(msg, res.status);
  }
  return res;
}

export const api = {
  async json(method, url, json) { return (await request(method, url, { json })).json(); },
  async get(url) { return (await request('GET', url)).json(); },
  async bytes(url) { const r = await request('GET', url); return { buffer: await r.arrayBuffer(), headers: r.headers }; },
  async upload(url, file) {
    return (await request('POST', url, { body: file, headers: { 'Content-Type': 'application/octet-stream' } })).json();
  },
  async blob(url) { const r = await request('GET', url); return { blob: await r.blob(), headers: r.headers }; },
};

// "IMS1" binary mesh (src/server/mesh_codec.h) -> indexed BufferGeometry with normals.
export function decodeMesh(buffer) {
  const dv = new DataView(buffer);
  const magic = String.fromCharCode(dv.getUint8(0), dv.getUint8(1), dv.getUint8(2), dv.getUint8(3));
  if (magic !== 'IMS1') throw new ApiError('the server sent a mesh in an unknown format');
  const nv = dv.getUint32(4, true), nf = dv.getUint32(8, true);
  const pos = new Float32Array(buffer, 12, nv * 3);
  const idx = new Uint32Array(buffer, 12 + nv * 12, nf * 3);
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(pos, 3));
  g.setIndex(new THREE.BufferAttribute(idx, 1));
  g.computeVertexNormals();
  g.computeBoundingBox();
  g.computeBoundingSphere();
  return g;
}

// The faces `faces` of an indexed geometry as a new geometry (the suggested segment).
export function subGeometry(geometry, faces) {
  const src = geometry.index.array;
  const idx = new Uint32Array(faces.length * 3);
  for (let k = 0; k < faces.length; ++k) {
    idx[3 * k] = src[3 * faces[k]]; idx[3 * k + 1] = src[3 * faces[k] + 1]; idx[3 * k + 2] = src[3 * faces[k] + 2];
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', geometry.getAttribute('position'));
  g.setAttribute('normal', geometry.getAttribute('normal'));
  g.setIndex(new THREE.BufferAttribute(idx, 1));
  g.computeBoundingBox();
  g.computeBoundingSphere();
  return g;
}
