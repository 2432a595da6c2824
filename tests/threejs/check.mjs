// Loads a GLB with three.js's own GLTFLoader, headless in Node.js, as a web
// viewer would, and checks what a three.js user relies on: the mesh and its
// name, every morph target present by name (morphTargetDictionary, which
// three.js fills from mesh.extras.targetNames), morph positions and normals
// (morphAttributes.position / .normal, so lighting follows the expressions),
// smooth vertex normals of unit length, and the node's transform.
//   node tests/threejs/check.mjs FILE.glb NAME,NAME,... [--no-normals]
// Prints one JSON line; exit 0 when every check holds, 1 otherwise.
import { readFileSync } from 'node:fs';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';

const [file, namesArg, flag] = process.argv.slice(2);
const expected = namesArg ? namesArg.split(',') : [];
const wantNormals = flag !== '--no-normals';
const bytes = readFileSync(file);
const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);

new GLTFLoader().parse(buffer, '', (gltf) => {
  const meshes = [];
  gltf.scene.traverse((o) => { if (o.isMesh) meshes.push(o); });
  const failures = [];
  const check = (ok, what) => { if (!ok) failures.push(what); };
  check(meshes.length === 1, `one mesh (${meshes.length})`);
  const mesh = meshes[0];
  const geometry = mesh.geometry;
  const dictionary = mesh.morphTargetDictionary || {};
  const names = Object.keys(dictionary).sort((a, b) => dictionary[a] - dictionary[b]);
  check(JSON.stringify(names) === JSON.stringify(expected), `morph targets by name: ${names.join(',')}`);
  const positions = geometry.morphAttributes.position || [];
  check(positions.length === expected.length, `morph positions (${positions.length})`);
  const normal = geometry.getAttribute('normal');
  const morphNormals = geometry.morphAttributes.normal || [];
  if (wantNormals) {
    check(normal !== undefined, 'vertex normals');
    check(morphNormals.length === expected.length, `morph normals (${morphNormals.length})`);
    let worst = 0;
    for (let i = 0; normal && i < normal.count; ++i)
      worst = Math.max(worst, Math.abs(Math.hypot(normal.getX(i), normal.getY(i), normal.getZ(i)) - 1));
    check(worst < 1e-5, `unit normals (worst ${worst})`);
  } else {
    check(normal === undefined && morphNormals.length === 0, 'no normals');
  }
  const p = mesh.getWorldPosition(mesh.position.clone());
  const s = mesh.getWorldScale(mesh.scale.clone());
  const report = {
    mesh: mesh.name, vertices: geometry.getAttribute('position').count, morph_targets: names.length,
    morph_normals: morphNormals.length, world_position: [p.x, p.y, p.z], world_scale: [s.x, s.y, s.z], failures,
  };
  console.log(JSON.stringify(report));
  process.exit(failures.length === 0 ? 0 : 1);
}, (error) => { console.log(JSON.stringify({ failures: [String(error)] })); process.exit(1); });
