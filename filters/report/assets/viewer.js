// lazyrig review page viewer: when a scan's card is opened, load its GLB with three.js
// (vendored under ./three/), play its first clip with an AnimationMixer and orbit-control it;
// closing the card frees the WebGL context. State is in window.lazyrigReview.viewers
// (scan path -> { mixer, clips, error }) for tests. Only textContent is ever set from data.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const viewers = new Map();
window.lazyrigReview = { viewers };

function note(box, text) {
  let p = box.querySelector('.note');
  if (!p) { p = document.createElement('p'); p.className = 'note'; box.appendChild(p); }
  p.textContent = text;
}

async function open(card) {
  const scan = card.dataset.scan;
  const box = card.querySelector('.viewer');
  if (!box || !card.dataset.glb || viewers.has(scan)) return;
  const state = { mixer: null, clips: 0, error: null, stop: null };
  viewers.set(scan, state);
  note(box, 'loading...');
  try {
    const gltf = await new GLTFLoader().loadAsync(card.dataset.glb);
    if (!card.open) { viewers.delete(scan); return; }
    const w = box.clientWidth || 360, h = box.clientHeight || 360;
    const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    renderer.setSize(w, h);
    const scene = new THREE.Scene();
    scene.background = new THREE.Color(0xeeeeff);
    scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.5));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(1, 2, 3);
    scene.add(sun);
    scene.add(gltf.scene);
    const box3 = new THREE.Box3().setFromObject(gltf.scene);
    const size = box3.getSize(new THREE.Vector3());
    const centre = box3.getCenter(new THREE.Vector3());
    const camera = new THREE.PerspectiveCamera(35, w / h, size.length() / 100, size.length() * 20);
    camera.position.copy(centre).add(new THREE.Vector3(0, 0, 1).multiplyScalar(size.y * 2.2));
    const controls = new OrbitControls(camera, renderer.domElement);
    controls.target.copy(centre);
    controls.update();
    const mixer = new THREE.AnimationMixer(gltf.scene);
    if (gltf.animations.length) mixer.clipAction(gltf.animations[0]).play();
    state.mixer = mixer;
    state.clips = gltf.animations.length;
    box.textContent = '';
    box.appendChild(renderer.domElement);
    const timer = new THREE.Timer();
    renderer.setAnimationLoop(() => {
      timer.update();
      mixer.update(timer.getDelta());
      controls.update();
      renderer.render(scene, camera);
    });
    state.stop = () => { renderer.setAnimationLoop(null); controls.dispose(); renderer.dispose(); renderer.forceContextLoss(); };
  } catch (err) {
    state.error = String(err);
    note(box, 'cannot load the GLB: ' + state.error);
  }
}

function close(card) {
  const state = viewers.get(card.dataset.scan);
  if (!state) return;
  if (state.stop) state.stop();
  viewers.delete(card.dataset.scan);
  const box = card.querySelector('.viewer');
  if (box) { box.textContent = ''; note(box, 'opening...'); }
}

for (const card of document.querySelectorAll('details.card')) {
  card.addEventListener('toggle', () => (card.open ? open(card) : close(card)));
  if (card.open) open(card);
}
