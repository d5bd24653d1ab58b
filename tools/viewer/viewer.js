// The walkthrough: loads the glTF that ?model= names, shows its vertex
// colours unlit (they are the solved light), starts from ?camera= (a Penumbra
// camera JSON, in the scene's units and axes), else the file's camera, else a
// view of the whole mesh, and walks with the keys and the mouse.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { EffectComposer } from 'three/addons/postprocessing/EffectComposer.js';
import { OutputPass } from 'three/addons/postprocessing/OutputPass.js';
import { RenderPass } from 'three/addons/postprocessing/RenderPass.js';

const params = new URLSearchParams(window.location.search);

function fail(message) {
  document.getElementById('error').textContent = message;
  document.title = 'error: ' + message;
  throw new Error(message);
}

/// Penumbra's scene coordinates to glTF's, as asset.extras records them:
/// metres, and a +Z-up scene turned to +Y up.
function toGltf(extras, p) {
  const s = extras.metres_per_unit ?? 1;
  const q = extras.scene_up_axis === '+Z' ? [p[0], p[2], -p[1]] : p;
  return new THREE.Vector3(q[0] * s, q[1] * s, q[2] * s);
}

function cameraFromJson(spec, extras, aspect) {
  const cam = new THREE.PerspectiveCamera(spec.fov_y_deg, aspect);
  cam.position.copy(toGltf(extras, spec.eye));
  const up = toGltf({ scene_up_axis: extras.scene_up_axis }, spec.up).normalize();
  cam.up.copy(up);
  cam.lookAt(toGltf(extras, spec.look_at));
  return cam;
}

function cameraFromFile(gltf, aspect) {
  const source = gltf.cameras[0];
  source.updateWorldMatrix(true, false);
  const cam = new THREE.PerspectiveCamera(source.fov, aspect, source.near, source.far);
  source.matrixWorld.decompose(cam.position, cam.quaternion, new THREE.Vector3());
  return cam;
}

function cameraFraming(box, aspect) {
  const centre = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3()).length();
  const cam = new THREE.PerspectiveCamera(45, aspect);
  cam.position.copy(centre).add(new THREE.Vector3(0, 0.25 * size, 1.1 * size));
  cam.lookAt(centre);
  return cam;
}

/// Fronts show the light; backs are black, as `penumbra render` draws them.
function showUnlit(root) {
  const backs = [];
  root.traverse((o) => {
    if (!o.isMesh) return;
    o.material = new THREE.MeshBasicMaterial({ vertexColors: o.geometry.hasAttribute('color'), side: THREE.FrontSide });
    const back = new THREE.Mesh(o.geometry, new THREE.MeshBasicMaterial({ color: 0x000000, side: THREE.BackSide }));
    backs.push([o, back]);
  });
  for (const [o, back] of backs) o.add(back);
}

/// Walking: yaw and pitch from dragging, motion from held keys.
function walker(camera, canvas, speed) {
  const held = new Set();
  const euler = new THREE.Euler().setFromQuaternion(camera.quaternion, 'YXZ');
  let drag = null;
  canvas.addEventListener('pointerdown', (e) => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener('pointerup', () => { drag = null; });
  canvas.addEventListener('pointermove', (e) => {
    if (!drag) return;
    euler.y -= 0.005 * (e.clientX - drag[0]);
    euler.x = Math.max(-1.55, Math.min(1.55, euler.x - 0.005 * (e.clientY - drag[1])));
    drag = [e.clientX, e.clientY];
    camera.quaternion.setFromEuler(euler);
  });
  window.addEventListener('keydown', (e) => {
    held.add(e.code);
    if (e.code === 'KeyH') document.getElementById('help').classList.toggle('hidden');
  });
  window.addEventListener('keyup', (e) => held.delete(e.code));
  window.addEventListener('blur', () => held.clear());
  const keys = { KeyW: [0, 0, -1], ArrowUp: [0, 0, -1], KeyS: [0, 0, 1], ArrowDown: [0, 0, 1],
                 KeyA: [-1, 0, 0], ArrowLeft: [-1, 0, 0], KeyD: [1, 0, 0], ArrowRight: [1, 0, 0],
                 KeyQ: [0, -1, 0], KeyE: [0, 1, 0] };
  return (seconds) => {
    const step = new THREE.Vector3();
    for (const code of held) if (keys[code]) step.add(new THREE.Vector3(...keys[code]));
    if (step.lengthSq() === 0) return false;
    const fast = held.has('ShiftLeft') || held.has('ShiftRight') ? 4 : 1;
    camera.translateOnAxis(step.normalize(), speed * fast * seconds);
    return true;
  };
}

async function main() {
  const model = params.get('model');
  if (!model) fail('no model: open index.html?model=PATH.glb');
  const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
  renderer.outputColorSpace = THREE.SRGBColorSpace;  // COLOR_0 is linear; the canvas is sRGB
  renderer.toneMapping = THREE.NoToneMapping;        // the exposure is already in COLOR_0
  renderer.setPixelRatio(window.devicePixelRatio);
  renderer.setSize(window.innerWidth, window.innerHeight);
  document.body.appendChild(renderer.domElement);

  const gltf = await new GLTFLoader().loadAsync(model).catch((e) => fail(`cannot load ${model}: ${e.message ?? e}`));
  const extras = gltf.asset?.extras ?? {};
  const scene = new THREE.Scene();
  scene.add(gltf.scene);
  showUnlit(gltf.scene);
  const box = new THREE.Box3().setFromObject(gltf.scene);
  const size = box.getSize(new THREE.Vector3()).length();
  const aspect = window.innerWidth / window.innerHeight;
  let camera;
  if (params.get('camera')) {
    const spec = await fetch(params.get('camera')).then((r) => (r.ok ? r.json() : fail(`cannot load ${params.get('camera')}: ${r.status}`)));
    camera = cameraFromJson(spec, extras, aspect);
  } else {
    camera = gltf.cameras.length ? cameraFromFile(gltf, aspect) : cameraFraming(box, aspect);
  }
  camera.near = Math.max(camera.near, 1e-4 * size);
  camera.far = Math.max(camera.far, 10 * (size + camera.position.distanceTo(box.getCenter(new THREE.Vector3()))));
  camera.updateProjectionMatrix();

  // Drawn into a linear half-float target with 4x multisampling, then
  // encoded as sRGB by the output pass: edges are averaged in linear light,
  // as penumbra render averages its samples, not in sRGB bytes.
  const target = new THREE.WebGLRenderTarget(window.innerWidth, window.innerHeight,
                                             { type: THREE.HalfFloatType, samples: 4 });
  const composer = new EffectComposer(renderer, target);
  composer.setPixelRatio(window.devicePixelRatio);
  composer.addPass(new RenderPass(scene, camera));
  composer.addPass(new OutputPass());
  const walk = walker(camera, renderer.domElement, 0.2 * size);
  window.addEventListener('resize', () => {
    camera.aspect = window.innerWidth / window.innerHeight;
    camera.updateProjectionMatrix();
    renderer.setSize(window.innerWidth, window.innerHeight);
    composer.setSize(window.innerWidth, window.innerHeight);
  });
  let last = performance.now();
  renderer.setAnimationLoop((now) => {
    walk(Math.min(0.1, (now - last) / 1000));
    last = now;
    composer.render();
    if (document.title !== 'ready') document.title = 'ready';
  });
}

main();
