// A 3D view (three.js, vendored): a GLB (object coloured by touch code, or a grasp scene) or a coloured point
// cloud, orbit with the mouse or the buttons under it, zoom with the wheel or the buttons. Objects are z-up in
// metres (the object frame), as the API serves them. The canvas is role="img" with a text label; the text beside
// each view (legend, parts, candidates) carries the same information for people who do not see it.

import { el } from './dom.js';

let threePromise = null;
/** The three.js bundle, loaded on first use (the graph view does not need it). */
export function loadThree() {
  threePromise ??= import('../vendor/three-bundle.min.js');
  return threePromise;
}

function webglAvailable() {
  try {
    const canvas = document.createElement('canvas');
    return Boolean(canvas.getContext('webgl2'));
  } catch {
    return false;
  }
}

export class Viewer {
  /** container: an element; label: the canvas's text alternative (updated with setLabel). */
  constructor(container, label) {
    this.container = container;
    this.label = label;
    this.ready = this._init();
  }

  async _init() {
    const c = this.container;
    c.replaceChildren();
    c.classList.add('viewer');
    c.dataset.state = 'empty';
    if (!webglAvailable()) {
      c.dataset.state = 'no-webgl';
      c.append(el('p', { class: 'viewer-message' }, 'This browser gives no WebGL: the 3D view is not available; '
        + 'the text beside it says what it would show.'));
      this.T = null;
      return;
    }
    const T = await loadThree();
    this.T = T;
    this.scene = new T.Scene();
    this.scene.background = new T.Color(0xf4f6f8);
    this.camera = new T.PerspectiveCamera(40, 1, 0.001, 100);
    this.camera.up.set(0, 0, 1);
    this.renderer = new T.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.outputColorSpace = T.SRGBColorSpace;
    const canvas = this.renderer.domElement;
    canvas.setAttribute('role', 'img');
    canvas.setAttribute('aria-label', this.label);
    canvas.tabIndex = 0;
    this.scene.add(new T.HemisphereLight(0xffffff, 0x8899aa, 1.6));
    const sun = new T.DirectionalLight(0xffffff, 1.4);
    sun.position.set(1, -1.5, 2);
    this.camera.add(sun);
    this.scene.add(this.camera);
    this.controls = new T.OrbitControls(this.camera, canvas);
    this.controls.enableDamping = false;
    this.controls.listenToKeyEvents(canvas); // arrow keys pan when the canvas has the focus
    this.controls.addEventListener('change', () => this.render());
    c.append(canvas, this._buttons());
    this.content = null;
    this._resize = new ResizeObserver(() => this.resize());
    this._resize.observe(c);
    this.resize();
  }

  _buttons() {
    const b = (text, title, fn) => el('button', { type: 'button', title, 'aria-label': title, onclick: fn }, text);
    return el('div', { class: 'viewer-buttons', role: 'group', 'aria-label': '3D view controls' },
      b('⟲', 'rotate left', () => this.rotate(-Math.PI / 8)),
      b('⟳', 'rotate right', () => this.rotate(Math.PI / 8)),
      b('+', 'zoom in', () => this.zoom(0.8)),
      b('−', 'zoom out', () => this.zoom(1.25)),
      b('⌂', 'reset view', () => this.fit()));
  }

  setLabel(text) {
    this.label = text;
    this.renderer?.domElement.setAttribute('aria-label', text);
  }

  resize() {
    if (!this.renderer) return;
    const w = Math.max(this.container.clientWidth, 50);
    const h = Math.max(this.container.clientHeight, 50);
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  render() {
    if (this.renderer) this.renderer.render(this.scene, this.camera);
  }

  _setContent(object) {
    if (this.content) {
      this.scene.remove(this.content);
      this.content.traverse((o) => {
        o.geometry?.dispose();
        (Array.isArray(o.material) ? o.material : [o.material]).forEach((m) => m?.dispose());
      });
    }
    this.content = object;
    this.scene.add(object);
    this.fit();
  }

  fit() {
    if (!this.content) return;
    const T = this.T;
    const box = new T.Box3().setFromObject(this.content);
    const centre = box.getCenter(new T.Vector3());
    const size = Math.max(box.getSize(new T.Vector3()).length(), 1e-3);
    this.controls.target.copy(centre);
    const dir = new T.Vector3(1.0, -1.6, 0.9).normalize();
    this.camera.position.copy(centre).addScaledVector(dir, size * 1.35);
    this.camera.near = size / 100;
    this.camera.far = size * 100;
    this.camera.updateProjectionMatrix();
    this.controls.update();
    this.render();
  }

  rotate(angle) {
    const T = this.T;
    if (!T) return;
    const offset = this.camera.position.clone().sub(this.controls.target);
    offset.applyAxisAngle(new T.Vector3(0, 0, 1), angle);
    this.camera.position.copy(this.controls.target).add(offset);
    this.controls.update();
  }

  zoom(factor) {
    if (!this.T) return;
    const offset = this.camera.position.clone().sub(this.controls.target).multiplyScalar(factor);
    this.camera.position.copy(this.controls.target).add(offset);
    this.controls.update();
  }

  /** Load a GLB from a URL; resolves to the node names and their base colours. */
  async showGLB(url) {
    await this.ready;
    if (!this.T) return [];
    this.container.dataset.state = 'loading';
    const loader = new this.T.GLTFLoader();
    let gltf;
    try {
      gltf = await loader.loadAsync(url);
    } catch (err) {
      this.container.dataset.state = 'error';
      throw err;
    }
    const nodes = [];
    gltf.scene.traverse((o) => {
      if (o.isMesh) nodes.push({ name: o.name, colour: `#${o.material.color.getHexString()}` });
    });
    this._setContent(gltf.scene);
    this.container.dataset.state = 'loaded';
    this.container.dataset.nodes = String(nodes.length);
    return nodes;
  }

  /**
   * Show one execution stage of a grasp scene ('pregrasp', 'grasp' or 'squeeze'): the scene's hand nodes are
   * ``hand/<link>`` (the grasp) and ``pregrasp/hand/<link>``, ``squeeze/hand/<link>`` (three.js drops the '/'
   * and ':' of node names); the shown stage's hand is drawn opaque, the other hands hidden, the object kept.
   * Returns how many hand nodes the stage has (0: the scene carries no such stage; the grasp hand stays).
   */
  showStage(stage) {
    if (!this.content) return 0;
    const stageOf = (name) => {
      if (name.startsWith('pregrasp')) return 'pregrasp';
      if (name.startsWith('squeeze')) return 'squeeze';
      return name.startsWith('hand') ? 'grasp' : null;
    };
    let shown = 0;
    const present = new Set();
    this.content.traverse((o) => { if (o.isMesh) present.add(stageOf(o.name)); });
    const target = present.has(stage) ? stage : 'grasp';
    this.content.traverse((o) => {
      if (!o.isMesh) return;
      const s = stageOf(o.name);
      if (s === null) return;
      o.visible = s === target;
      if (o.visible) {
        o.material.opacity = 1;
        o.material.transparent = false;
        if (s === stage) shown += 1;
      }
    });
    this.container.dataset.stage = stage;
    this.container.dataset.stageNodes = String(shown);
    this.render();
    return shown;
  }

  /** Show points (n x 3, metres) with a colour per point (hex strings). */
  async showPoints(points, colours) {
    await this.ready;
    if (!this.T) return;
    const T = this.T;
    const pos = new Float32Array(points.length * 3);
    const col = new Float32Array(points.length * 3);
    const c = new T.Color();
    points.forEach((p, i) => {
      pos.set(p, i * 3);
      c.set(colours[i]);
      col.set([c.r, c.g, c.b], i * 3);
    });
    const geometry = new T.BufferGeometry();
    geometry.setAttribute('position', new T.Float32BufferAttribute(pos, 3));
    geometry.setAttribute('color', new T.Float32BufferAttribute(col, 3));
    const box = new T.Box3().setFromBufferAttribute(geometry.getAttribute('position'));
    const size = box.getSize(new T.Vector3()).length();
    const material = new T.PointsMaterial({ size: size / 60, vertexColors: true, sizeAttenuation: true });
    this._setContent(new T.Points(geometry, material));
    this.container.dataset.state = 'loaded';
    this.container.dataset.points = String(points.length);
  }
}
