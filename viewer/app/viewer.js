// The viewer page: reads the scene description from `handsplat view`, then for the chosen frame, stage
// and mode fetches every agent's posed Gaussians (.splat, drawn by Spark) or posed mesh, and draws them
// from the input camera, orbitable. When a choice is fully drawn (loaded, sorted, rendered),
// document.body.dataset.drawn names it ("frame 3, joint, gaussians"): the browser test waits on that.
// Routes and formats: docs/viewer.md.

import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { SparkRenderer, SplatMesh } from "@sparkjsdev/spark";
import { placeAtInput } from "./camera.js";
import { meshGeometry } from "./formats.js";

const STAGE_LABELS = { initial: "initial estimate", single: "stage 1", joint: "stage 2" };
const AGENT_COLOURS = { right: 0xd9a066, left: 0x6f9fd8, object: 0x8cc084 };
const $ = (id) => document.getElementById(id);

function setStatus(text, error = false) {
  $("status").textContent = text;
  $("status").classList.toggle("error", error);
}

async function fetchOk(url, as = "arrayBuffer") {
  const res = await fetch(url);
  if (!res.ok) throw new Error(`${url}: ${res.status} ${(await res.text()).trim()}`);
  return res[as]();
}

const info = await fetchOk("/api/scene", "json");
const cam = info.camera;
const params = new URLSearchParams(location.search);
// Drawn at an integer multiple of the input size, so a pixel of the input is a block of the view.
const zoom = Number(params.get("zoom")) || Math.max(1, Math.round(512 / Math.max(cam.width, cam.height)));

// Spark's options follow handsplat's render contract (docs/rasterizer.md): 0.3 px² added to every
// projected covariance without opacity compensation, α below 1/255 dropped (the Gaussian's footprint
// then ends at sqrt(2 ln 255) ≈ 3.33 σ), front-to-back order by view depth, not distance.
const renderer = new THREE.WebGLRenderer({ antialias: false });
renderer.setPixelRatio(1);
renderer.setSize(cam.width * zoom, cam.height * zoom);
renderer.setClearColor(0x000000, 1);
$("view3d").append(renderer.domElement);
const spark = new SparkRenderer({
  renderer,
  preBlurAmount: 0.3,
  blurAmount: 0,
  minAlpha: 1 / 255,
  maxStdDev: Math.sqrt(2 * Math.log(255)),
  sortRadial: false,
});
const scene = new THREE.Scene();
scene.add(spark);
const camera = new THREE.PerspectiveCamera();
const target = placeAtInput(camera, cam, info.centre);
// The mesh view's lights ride with the camera.
scene.add(camera, new THREE.AmbientLight(0xffffff, 0.6));
const headlight = new THREE.DirectionalLight(0xffffff, 1.6);
camera.add(headlight, headlight.target);
headlight.position.set(0, 0, 0);
headlight.target.position.set(0, 0, -1);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.copy(target);
controls.update();
controls.saveState();

const img = $("input");
img.width = cam.width * zoom;
img.height = cam.height * zoom;

// What is shown: one entry per agent, its Gaussians or its mesh.
const state = { frame: 0, stage: info.stages[info.stages.length - 1], meshes: false, visible: {} };
let shown = [];  // [{agent, object}]
let request = 0;  // the latest choice; older loads are dropped when they finish
let pendingDrawn = null;
let settledFrames = 0;

async function loadAgent(agent, frame, stage, meshes) {
  const base = `/api/frames/${frame}/${stage}/${agent}`;
  if (meshes) {
    const material = new THREE.MeshLambertMaterial({ color: AGENT_COLOURS[agent] ?? 0xcccccc, side: THREE.DoubleSide });
    return new THREE.Mesh(meshGeometry(await fetchOk(`${base}.mesh`)), material);
  }
  const splats = new SplatMesh({ fileBytes: await fetchOk(`${base}.splat`), fileType: "splat", extSplats: true });
  await splats.initialized;
  return splats;
}

function dispose(object) {
  if (object instanceof SplatMesh) object.dispose();
  else {
    object.geometry.dispose();
    object.material.dispose();
  }
}

async function show() {
  const id = ++request;
  const { frame, stage, meshes } = state;
  const key = `frame ${frame}, ${stage}, ${meshes ? "meshes" : "gaussians"}`;
  setStatus(`loading ${key}…`);
  img.src = `/api/frames/${frame}/input.png`;
  try {
    const objects = await Promise.all(info.agents.map((agent) => loadAgent(agent, frame, stage, meshes)));
    if (id !== request) return objects.forEach(dispose);
    for (const { object } of shown) {
      scene.remove(object);
      dispose(object);
    }
    shown = info.agents.map((agent, i) => ({ agent, object: objects[i] }));
    for (const { agent, object } of shown) {
      object.visible = state.visible[agent];
      scene.add(object);
    }
    pendingDrawn = key;
    settledFrames = 0;
    setStatus(`source frame ${info.frames[frame]}, ${STAGE_LABELS[stage] ?? stage}`);
  } catch (error) {
    if (id !== request) return;
    setStatus(String(error.message ?? error), true);
    console.error(error);
  }
}

// Rendering runs every animation frame; a choice counts as drawn once Spark has no sort pending for a
// few frames in a row after its objects went in.
renderer.setAnimationLoop(() => {
  controls.update();
  renderer.render(scene, camera);
  if (pendingDrawn === null) return;
  settledFrames = spark.sorting || spark.sortDirty ? 0 : settledFrames + 1;
  if (settledFrames >= 3) {
    document.body.dataset.drawn = pendingDrawn;
    pendingDrawn = null;
  }
});

// Controls.
$("folder").textContent = `${info.folder} · ${info.frames.length} frames · ${info.device}`;
const slider = $("frame");
slider.max = String(info.frames.length - 1);
const frameLabel = () => {
  $("frame-label").textContent = `frame ${state.frame + 1} / ${info.frames.length} (source ${info.frames[state.frame]})`;
};
slider.addEventListener("input", () => {
  state.frame = Number(slider.value);
  frameLabel();
  show();
});
for (const stage of info.stages) $("stage").append(new Option(STAGE_LABELS[stage] ?? stage, stage));
$("stage").value = state.stage;
$("stage").addEventListener("change", () => {
  state.stage = $("stage").value;
  show();
});
$("meshes").addEventListener("change", () => {
  state.meshes = $("meshes").checked;
  show();
});
for (const agent of info.agents) {
  state.visible[agent] = true;
  const box = Object.assign(document.createElement("input"), { type: "checkbox", checked: true, id: `agent-${agent}` });
  box.addEventListener("change", () => {
    state.visible[agent] = box.checked;
    for (const s of shown) if (s.agent === agent) s.object.visible = box.checked;
  });
  const label = document.createElement("label");
  label.append(box, ` ${agent}`);
  label.style.borderBottom = `3px solid #${(AGENT_COLOURS[agent] ?? 0xcccccc).toString(16).padStart(6, "0")}`;
  $("agents").append(label);
}
$("home").addEventListener("click", () => controls.reset());

let player = null;
$("play").addEventListener("click", () => {
  if (player) {
    clearInterval(player);
    player = null;
    $("play").textContent = "play";
    return;
  }
  $("play").textContent = "pause";
  player = setInterval(() => {
    if (pendingDrawn !== null) return;  // the last frame is still loading or sorting: wait for it
    state.frame = (state.frame + 1) % info.frames.length;
    slider.value = String(state.frame);
    frameLabel();
    show();
  }, 1000 / (info.fps || 10));
});

// The scores table: summary.json's masked PSNR and HOLD's metrics per stage.
async function showMetrics() {
  const table = $("metrics");
  let summary;
  try {
    summary = await fetchOk("/files/summary.json", "json");
  } catch {
    table.textContent = "no summary.json in this folder (an unfinished run)";
    return;
  }
  const metrics = summary.metrics ?? {};
  const columns = [
    ["PSNR union (dB)", (s) => summary.psnr_masked_db?.[s]],
    ...info.agents.map((a) => [`PSNR ${a} (dB)`, (s) => summary.psnr_agent_db?.[s]?.[a]]),
    ["CD_h (cm²)", (s) => metrics[s]?.cd_h],
    ["CD (cm²)", (s) => metrics[s]?.cd],
    ["F5 (%)", (s) => metrics[s]?.f5],
    ["F10 (%)", (s) => metrics[s]?.f10],
    ["MPJPE (mm)", (s) => metrics[s]?.mpjpe],
  ];
  const row = (cells, tag) => {
    const tr = document.createElement("tr");
    for (const c of cells) tr.append(Object.assign(document.createElement(tag), { textContent: c }));
    return tr;
  };
  table.append(row(["stage", ...columns.map(([name]) => name)], "th"));
  for (const stage of ["initial", "single", "joint"]) {
    if (summary.psnr_masked_db?.[stage] === undefined) continue;
    const values = columns.map(([, get]) => get(stage));
    table.append(row([STAGE_LABELS[stage], ...values.map((v) => (typeof v === "number" ? v.toFixed(2) : "–"))], "td"));
  }
}

frameLabel();
showMetrics();
show();
