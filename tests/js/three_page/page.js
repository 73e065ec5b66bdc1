// Loads a lazyrig GLB with three.js GLTFLoader, plays its clip with an AnimationMixer and
// reports, at each requested time, the skinned bounding box and the mean skinned position of
// each requested vertex group (e.g. the two feet). Renders the last time for a screenshot;
// with keep=1 the file's own materials (and textures) are drawn, and colours=r,g,b;r,g,b
// counts the rendered pixels of each colour's chromaticity (result.colourPixels).
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';

function skinnedState(root, groups) {
  root.updateMatrixWorld(true);
  const box = new THREE.Box3();
  const v = new THREE.Vector3();
  const means = {};
  let mesh = null;
  root.traverse((obj) => { if (obj.isSkinnedMesh && !mesh) mesh = obj; });
  const pos = mesh.geometry.attributes.position;
  for (let i = 0; i < pos.count; i++) {
    mesh.getVertexPosition(i, v);  // applies the bone transforms (SkinnedMesh.applyBoneTransform)
    v.applyMatrix4(mesh.matrixWorld);
    box.expandByPoint(v);
  }
  for (const [name, ids] of Object.entries(groups)) {
    const acc = new THREE.Vector3();
    for (const i of ids) {
      mesh.getVertexPosition(i, v);
      v.applyMatrix4(mesh.matrixWorld);
      acc.add(v);
    }
    means[name] = acc.divideScalar(Math.max(ids.length, 1)).toArray();
  }
  return { min: box.min.toArray(), max: box.max.toArray(), means };
}

function countColours(renderer, spec) {
  // Pixels whose chromaticity (r, g, b) / (r + g + b) is within 0.08 of each target's and
  // not dark: shading changes brightness, not hue, so a lit texture colour still counts.
  const gl = renderer.getContext();
  const w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
  const px = new Uint8Array(w * h * 4);
  gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
  const targets = spec.split(';').map((t) => t.split(',').map(Number));
  const counts = targets.map(() => 0);
  for (let i = 0; i < w * h; i++) {
    const r = px[4 * i], g = px[4 * i + 1], b = px[4 * i + 2], s = r + g + b;
    if (s < 60) continue;
    targets.forEach(([tr, tg, tb], k) => {
      const ts = tr + tg + tb;
      const d = Math.hypot(r / s - tr / ts, g / s - tg / ts, b / s - tb / ts);
      if (d < 0.08) counts[k] += 1;
    });
  }
  return counts;
}

async function run() {
  const params = new URLSearchParams(location.search);
  const times = (params.get('times') || '0').split(',').map(Number);
  const result = { ok: false, states: [] };
  try {
    const groups = params.get('groups') ? await (await fetch(params.get('groups'))).json() : {};
    const gltf = await new GLTFLoader().loadAsync(params.get('glb'));
    const root = gltf.scene;
    let skinned = 0, bones = 0;
    root.traverse((o) => { if (o.isSkinnedMesh) { skinned += 1; bones = o.skeleton.bones.length; } });
    result.skinnedMeshes = skinned;
    result.bones = bones;
    result.clips = gltf.animations.map((c) => ({ name: c.name, duration: c.duration, tracks: c.tracks.length }));
    const mixer = new THREE.AnimationMixer(root);
    mixer.clipAction(gltf.animations[0]).play();
    for (const t of times) {
      mixer.setTime(t);
      result.states.push(skinnedState(root, groups));
    }
    try {  // a picture for the artifact; WebGL may be unavailable without a GPU
      const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
      renderer.setSize(640, 640);
      document.body.appendChild(renderer.domElement);
      const scene = new THREE.Scene();
      scene.background = new THREE.Color(0xf4f4f4);
      scene.add(new THREE.HemisphereLight(0xffffff, 0x666666, 2.5));
      if (params.get('keep') !== '1') {
        root.traverse((o) => { if (o.isMesh) o.material = new THREE.MeshNormalMaterial(); });
      }
      scene.add(root);
      const last = result.states[result.states.length - 1];
      const min = new THREE.Vector3(...last.min), max = new THREE.Vector3(...last.max);
      const centre = min.clone().add(max).multiplyScalar(0.5);
      const size = max.clone().sub(min).length();
      const camera = new THREE.PerspectiveCamera(35, 1, size / 100, size * 10);
      const up = new THREE.Vector3(...(params.get('up') || '0,1,0').split(',').map(Number));
      const front = new THREE.Vector3(...(params.get('front') || '0,0,1').split(',').map(Number));
      camera.up.copy(up);
      camera.position.copy(centre).addScaledVector(front, size * 1.6).addScaledVector(up, size * 0.1);
      camera.lookAt(centre);
      renderer.render(scene, camera);
      result.rendered = true;
      if (params.get('colours')) result.colourPixels = countColours(renderer, params.get('colours'));
    } catch (err) {
      result.rendered = false;
      result.renderError = String(err);
    }
    result.ok = true;
  } catch (err) {
    result.error = String(err && err.stack ? err.stack : err);
  }
  window.__result = result;
}

run();
