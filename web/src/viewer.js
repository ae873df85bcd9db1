// The main 3D view: the query (green), the mock-up parts (blue), orbit / pan / zoom with
// OrbitControls, frame-all, picking, and the TransformControls gizmo on the selected part.
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import { TransformControls } from 'three/examples/jsm/controls/TransformControls.js';

// Frees what an object and its descendants hold on the GPU: geometries, materials and the
// materials' textures. Objects disposed here must not be drawn again.
export function disposeObject(root) {
  root.traverse((o) => {
    if (o.geometry) o.geometry.dispose();
    const materials = Array.isArray(o.material) ? o.material : (o.material ? [o.material] : []);
    for (const m of materials) {
      for (const v of Object.values(m)) if (v && v.isTexture) v.dispose();
      m.dispose();
    }
  });
}

export const COLORS = { query: 0x3cb44b, part: 0x3f6fe8, partSelected: 0x6f98ff, suggestion: 0xe0443a, source: 0x9aa3b5 };

export class Viewer {
  constructor(container) {
    this.container = container;
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
    this.renderer.setClearColor(0x1b1e24);
    container.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(40, 1, 0.001, 1000);
    this.camera.position.set(2, 1.5, 2.5);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x334455, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(3, 5, 4);
    this.scene.add(sun);
    const fill = new THREE.DirectionalLight(0xffffff, 0.5);
    fill.position.set(-4, -2, -3);
    this.scene.add(fill);
    this.grid = new THREE.GridHelper(4, 20, 0x3a404c, 0x2a2f38);
    this.scene.add(this.grid);

    this.orbit = new OrbitControls(this.camera, this.renderer.domElement);
    this.orbit.enableDamping = false;
    this.gizmo = new TransformControls(this.camera, this.renderer.domElement);
    this.gizmo.setSize(0.9);
    this.scene.add(this.gizmo.getHelper());
    this.gizmo.addEventListener('dragging-changed', (e) => {
      this.orbit.enabled = !e.value;
      if (!e.value && this.gizmo.object && this.onTransformEnd) this.onTransformEnd(this.gizmo.object.userData.partId, this.gizmo.object.matrix.clone());
    });
    this.gizmo.addEventListener('objectChange', () => this.keepUniformScale());

    this.query = null;
    this.parts = new Map(); // part id -> { mesh, version }
    this.selected = null;
    this.onSelect = null;
    this.onTransformEnd = null;

    const ray = new THREE.Raycaster();
    let down = null;
    this.renderer.domElement.addEventListener('pointerdown', (e) => { down = [e.clientX, e.clientY]; });
    this.renderer.domElement.addEventListener('pointerup', (e) => {
      if (!down || Math.hypot(e.clientX - down[0], e.clientY - down[1]) > 4 || this.gizmo.dragging) return;
      const r = this.renderer.domElement.getBoundingClientRect();
      ray.setFromCamera(new THREE.Vector2(((e.clientX - r.left) / r.width) * 2 - 1, -((e.clientY - r.top) / r.height) * 2 + 1), this.camera);
      const hits = ray.intersectObjects([...this.parts.values()].map((p) => p.mesh), false);
      if (hits.length) this.select(hits[0].object.userData.partId);
      else if (!this.gizmo.axis) this.select(null);
    });

    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
    const loop = () => { this.renderer.render(this.scene, this.camera); requestAnimationFrame(loop); };
    loop();
  }

  resize() {
    const w = Math.max(1, this.container.clientWidth), h = Math.max(1, this.container.clientHeight);
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
  }

  keepUniformScale() {
    const o = this.gizmo.object;
    if (!o || this.gizmo.mode !== 'scale') return;
    const prev = o.userData.lastScale || 1;
    const s = o.scale;
    // The axis the user dragged changed the most; the others follow it (uniform scale).
    const pick = [s.x, s.y, s.z].reduce((a, b) => (Math.abs(b - prev) > Math.abs(a - prev) ? b : a));
    const v = Math.max(0.01, pick);
    s.set(v, v, v);
    o.userData.lastScale = v;
  }

  setQuery(geometry) {
    if (this.query) { this.scene.remove(this.query); disposeObject(this.query); }
    this.query = new THREE.Mesh(geometry, new THREE.MeshStandardMaterial({ color: COLORS.query, flatShading: true, roughness: 0.6, side: THREE.DoubleSide }));
    this.query.name = 'query';
    this.scene.add(this.query);
    for (const id of [...this.parts.keys()]) this.removePart(id);
    const box = geometry.boundingBox;
    this.grid.position.set((box.min.x + box.max.x) / 2, box.min.y, (box.min.z + box.max.z) / 2);
    const size = box.getSize(new THREE.Vector3()).length();
    this.grid.scale.setScalar(Math.max(size, 1e-3) / 2);
    this.frameAll();
  }

  setPart(part, geometry) {
    let p = this.parts.get(part.id);
    if (!p) {
      const mesh = new THREE.Mesh(geometry, new THREE.MeshStandardMaterial({ color: COLORS.part, flatShading: true, roughness: 0.5, side: THREE.DoubleSide }));
      mesh.userData.partId = part.id;
      mesh.matrixAutoUpdate = true;
      this.scene.add(mesh);
      p = { mesh, version: 0 };
      this.parts.set(part.id, p);
    } else if (geometry) {
      p.mesh.geometry.dispose();
      p.mesh.geometry = geometry;
    }
    p.version = part.version;
    const m = new THREE.Matrix4().fromArray(part.transform);
    m.decompose(p.mesh.position, p.mesh.quaternion, p.mesh.scale);
    p.mesh.userData.lastScale = p.mesh.scale.x;
    p.mesh.updateMatrix();
    this.highlight();
  }

  updatePartTransform(part) {
    const p = this.parts.get(part.id);
    if (!p) return;
    new THREE.Matrix4().fromArray(part.transform).decompose(p.mesh.position, p.mesh.quaternion, p.mesh.scale);
    p.mesh.updateMatrix();
  }

  removePart(id) {
    const p = this.parts.get(id);
    if (!p) return;
    if (this.selected === id) this.select(null);
    this.scene.remove(p.mesh);
    disposeObject(p.mesh);
    this.parts.delete(id);
  }

  select(id) {
    this.selected = id != null && this.parts.has(id) ? id : null;
    if (this.selected != null) this.gizmo.attach(this.parts.get(this.selected).mesh);
    else this.gizmo.detach();
    this.highlight();
    if (this.onSelect) this.onSelect(this.selected);
  }

  highlight() {
    for (const [id, p] of this.parts) {
      p.mesh.material.color.setHex(id === this.selected ? COLORS.partSelected : COLORS.part);
      p.mesh.material.emissive.setHex(id === this.selected ? 0x10204a : 0x000000);
    }
  }

  setMode(mode) { this.gizmo.setMode(mode); }

  frameAll() {
    const box = new THREE.Box3();
    if (this.query) box.expandByObject(this.query);
    for (const p of this.parts.values()) box.expandByObject(p.mesh);
    if (box.isEmpty()) return;
    const c = box.getCenter(new THREE.Vector3());
    const r = Math.max(box.getSize(new THREE.Vector3()).length() / 2, 1e-3);
    const dir = this.camera.position.clone().sub(this.orbit.target).normalize();
    if (!isFinite(dir.x) || dir.lengthSq() < 0.5) dir.set(0.6, 0.45, 0.75).normalize();
    const dist = r / Math.sin(THREE.MathUtils.degToRad(this.camera.fov / 2)) * 1.05;
    this.orbit.target.copy(c);
    this.camera.position.copy(c).addScaledVector(dir, dist);
    this.camera.near = dist / 100;
    this.camera.far = dist * 100;
    this.camera.updateProjectionMatrix();
    this.orbit.update();
  }

  // Screen position (CSS pixels, page coordinates) of a part's origin, where the gizmo's centre is.
  screenPosition(id) {
    const p = this.parts.get(id);
    if (!p) return null;
    const v = p.mesh.getWorldPosition(new THREE.Vector3()).project(this.camera);
    const r = this.renderer.domElement.getBoundingClientRect();
    return { x: r.left + (v.x + 1) / 2 * r.width, y: r.top + (1 - v.y) / 2 * r.height };
  }
}

// One offscreen renderer shared by every suggestion card (browsers allow few WebGL contexts):
// each card's scene is rendered once and copied into the card's 2D canvas.
export class Thumbnailer {
  constructor(width = 400, height = 300) {
    this.w = width; this.h = height;
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setSize(width, height, false);
    this.renderer.setClearColor(0x101216);
    this.camera = new THREE.PerspectiveCamera(35, width / height, 0.01, 100);
    this.scene = new THREE.Scene();
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x334455, 1.8));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(3, 5, 4);
    this.scene.add(sun);
    this.sourceMat = new THREE.MeshStandardMaterial({ color: COLORS.source, transparent: true, opacity: 0.22, depthWrite: false, flatShading: true, side: THREE.DoubleSide });
    this.wireMat = new THREE.LineBasicMaterial({ color: 0x8890a0, transparent: true, opacity: 0.25 });
    this.partMat = new THREE.MeshStandardMaterial({ color: COLORS.suggestion, emissive: 0x3a0806, flatShading: true, roughness: 0.5, side: THREE.DoubleSide });
  }

  // Draws the source model faintly (and as faint edges) with the segment in red into `canvas`.
  // Holds nothing on the GPU afterwards: both geometries are released from it (they stay usable,
  // and are uploaded again when drawn again), so cards cost only their 2D canvas.
  draw(canvas, sourceGeometry, segmentGeometry, view = { azimuth: 0.7, elevation: 0.45 }) {
    const group = new THREE.Group();
    const src = new THREE.Mesh(sourceGeometry, this.sourceMat);
    src.renderOrder = 2;
    const part = new THREE.Mesh(segmentGeometry, this.partMat);
    part.renderOrder = 1;
    const edges = new THREE.LineSegments(new THREE.EdgesGeometry(sourceGeometry, 30), this.wireMat);
    group.add(part, src, edges);
    this.scene.add(group);
    const box = new THREE.Box3().setFromObject(src);
    const c = box.getCenter(new THREE.Vector3());
    const r = box.getSize(new THREE.Vector3()).length() / 2;
    const d = r / Math.sin(THREE.MathUtils.degToRad(this.camera.fov / 2)) * 0.95;
    this.camera.position.set(c.x + d * Math.cos(view.elevation) * Math.sin(view.azimuth), c.y + d * Math.sin(view.elevation),
      c.z + d * Math.cos(view.elevation) * Math.cos(view.azimuth));
    this.camera.lookAt(c);
    this.renderer.render(this.scene, this.camera);
    canvas.width = this.w; canvas.height = this.h;
    canvas.getContext('2d').drawImage(this.renderer.domElement, 0, 0);
    this.scene.remove(group);
    edges.geometry.dispose();
    segmentGeometry.dispose();
    sourceGeometry.dispose();
  }
}
