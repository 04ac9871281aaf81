// The mesh message of `handsplat view` (docs/viewer.md): uint32 magic "HSM1", vertex count V, face
// count F, then float32 positions [V, 3] and uint32 vertex ids [F, 3], little-endian. The Gaussians
// need no code here: they come as .splat, which Spark reads itself.

import * as THREE from "three";

const MESH_MAGIC = 0x314d5348;

export function meshGeometry(buffer) {
  const [magic, vertices, faces] = new Uint32Array(buffer, 0, 3);
  if (magic !== MESH_MAGIC || buffer.byteLength !== 12 + 12 * (vertices + faces))
    throw new Error(`not a handsplat mesh message (${buffer.byteLength} bytes)`);
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute("position", new THREE.BufferAttribute(new Float32Array(buffer, 12, vertices * 3), 3));
  geometry.setIndex(new THREE.BufferAttribute(new Uint32Array(buffer, 12 + 12 * vertices, faces * 3), 1));
  geometry.computeVertexNormals();
  return geometry;
}
