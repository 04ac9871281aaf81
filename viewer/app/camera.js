// The reconstruction's input camera as a three.js camera. handsplat's cameras have OpenCV axes (x right,
// y down, z forward) and pinhole intrinsics with pixel edges at integer coordinates (docs/rasterizer.md,
// render contract); three.js cameras look down their -z with y up. A 180° turn about x maps one onto
// the other, and the projection below puts every point on the pixel the engine's rasterizer puts it.

import * as THREE from "three";

// OpenGL projection of the pinhole: x_ndc = 2u/W - 1 with u = fx·x/z + cx, y_ndc = 1 - 2v/H.
export function inputProjection({ width, height, fx, fy, cx, cy }, near, far) {
  return new THREE.Matrix4().set(
    (2 * fx) / width, 0, 1 - (2 * cx) / width, 0,
    0, (2 * fy) / height, (2 * cy) / height - 1, 0,
    0, 0, -(far + near) / (far - near), (-2 * far * near) / (far - near),
    0, 0, -1, 0,
  );
}

// Puts `camera` where the input camera is (world_to_camera is row-major), with the projection fixed
// to the intrinsics, its up vector the input camera's up (OrbitControls orbits about it), and returns
// the orbit target: the point on the optical axis at the depth of `centre`, so orbiting starts from
// exactly the input view.
export function placeAtInput(camera, cam, centre, far = 100) {
  const worldToCamera = new THREE.Matrix4().set(...cam.world_to_camera);
  const cameraToWorld = worldToCamera.invert().multiply(new THREE.Matrix4().makeRotationX(Math.PI));
  cameraToWorld.decompose(camera.position, camera.quaternion, new THREE.Vector3());
  camera.up.set(0, 1, 0).applyQuaternion(camera.quaternion);
  camera.near = cam.near;
  camera.far = far;
  // Kept whoever asks three.js to recompute it (OrbitControls.reset() does, from fov and aspect).
  const projection = inputProjection(cam, cam.near, far);
  camera.updateProjectionMatrix = () => {
    camera.projectionMatrix.copy(projection);
    camera.projectionMatrixInverse.copy(projection).invert();
  };
  camera.updateProjectionMatrix();
  camera.updateMatrixWorld(true);
  const forward = new THREE.Vector3(0, 0, -1).applyQuaternion(camera.quaternion);
  const depth = new THREE.Vector3(...centre).sub(camera.position).dot(forward);
  return camera.position.clone().addScaledVector(forward, depth > 0 ? depth : 0.5);
}
