// Loads one FBX (and optionally a GLB of the same rig) with three.js, plays the clip and
// reports the skinned bounding box at the requested times, in the file's own coordinates.
import * as THREE from 'three';
import { FBXLoader } from 'three/addons/loaders/FBXLoader.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';

const warnings = [];
const origWarn = console.warn;
console.warn = (...args) => { warnings.push(args.map(String).join(' ')); origWarn(...args); };

function skinnedBox(root) {
  root.updateMatrixWorld(true);
  const box = new THREE.Box3();
  const v = new THREE.Vector3();
  let count = 0;
  root.traverse((obj) => {
    if (!obj.isSkinnedMesh) return;
    const pos = obj.geometry.attributes.position;
    for (let i = 0; i < pos.count; i++) {
      obj.getVertexPosition(i, v);   // applies the bone transforms of a SkinnedMesh
      v.applyMatrix4(obj.matrixWorld);
      box.expandByPoint(v);
    }
    count += pos.count;
  });
  return { min: box.min.toArray(), max: box.max.toArray(), vertices: count };
}

function describe(root, clips, times) {
  const skinned = [];
  root.traverse((obj) => { if (obj.isSkinnedMesh) skinned.push(obj); });
  const bones = new Set();
  const boneParents = {};
  root.traverse((obj) => {
    if (!obj.isBone) return;
    bones.add(obj.name);
    boneParents[obj.name] = obj.parent && obj.parent.isBone ? obj.parent.name : null;
  });
  const out = {
    skinnedMeshes: skinned.length,
    skeletonBones: skinned.length ? skinned[0].skeleton.bones.length : 0,
    boneObjects: bones.size,
    boneParents,
    clips: clips.map((c) => ({ name: c.name, duration: c.duration, tracks: c.tracks.length })),
    times,
    boxes: [],  // one per requested time, in order
  };
  const mixer = new THREE.AnimationMixer(root);
  const action = clips.length ? mixer.clipAction(clips[0]) : null;
  if (action) action.play();
  for (const t of times) {
    mixer.setTime(t);
    out.boxes.push(skinnedBox(root));
  }
  return out;
}

// One check: load `fbxUrl` (and `glbUrl`, if given), sample the clip at `times` (seconds).
async function check(fbxUrl, glbUrl, times) {
  warnings.length = 0;
  const result = { ok: false };
  try {
    const fbxRoot = await new FBXLoader().loadAsync(fbxUrl);
    const upAxis = fbxRoot.rotation.x;
    fbxRoot.rotation.set(0, 0, 0);  // undo the loader's Z-up turn: compare in file coordinates
    result.fbx = describe(fbxRoot, fbxRoot.animations, times);
    result.fbx.loaderRotationX = upAxis;
    result.fbx.unitScaleFactor = fbxRoot.userData.unitScaleFactor ?? null;
    if (glbUrl) {
      const gltf = await new GLTFLoader().loadAsync(glbUrl);
      result.glb = describe(gltf.scene, gltf.animations, times);
    }
    result.ok = true;
  } catch (err) {
    result.error = String(err && err.stack ? err.stack : err);
  }
  result.warnings = warnings.slice();
  return result;
}

// A picture for the test artifacts: the FBX as three.js shows it (loader's own up-axis turn
// kept), one view per time side by side. Returns false when WebGL is unavailable.
async function render(fbxUrl, times) {
  document.querySelectorAll('canvas').forEach((c) => c.remove());
  try {
    const root = await new FBXLoader().loadAsync(fbxUrl);
    const size = 360;
    const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    renderer.setSize(size * times.length, size);
    renderer.setScissorTest(true);
    document.body.appendChild(renderer.domElement);
    const scene = new THREE.Scene();
    scene.background = new THREE.Color(0xf4f4f4);
    root.traverse((o) => { if (o.isMesh) o.material = new THREE.MeshNormalMaterial(); });
    scene.add(root);
    const mixer = new THREE.AnimationMixer(root);
    if (root.animations.length) mixer.clipAction(root.animations[0]).play();
    times.forEach((t, i) => {
      mixer.setTime(t);
      const box = skinnedBox(root);
      const min = new THREE.Vector3(...box.min), max = new THREE.Vector3(...box.max);
      const centre = min.clone().add(max).multiplyScalar(0.5);
      const extent = max.clone().sub(min).length();
      const camera = new THREE.PerspectiveCamera(35, 1, extent / 100, extent * 10);
      camera.position.copy(centre).add(new THREE.Vector3(0.35, 0.15, 1).multiplyScalar(extent * 1.4));
      camera.lookAt(centre);
      renderer.setViewport(i * size, 0, size, size);
      renderer.setScissor(i * size, 0, size, size);
      renderer.render(scene, camera);
    });
    return true;
  } catch (err) {
    return String(err);
  }
}

window.lazyrigCheck = check;
window.lazyrigRender = render;
const params = new URLSearchParams(location.search);
if (params.get('fbx')) {
  const times = (params.get('times') || '0').split(',').map(Number);
  check(params.get('fbx'), params.get('glb'), times).then((r) => { window.__result = r; });
}
