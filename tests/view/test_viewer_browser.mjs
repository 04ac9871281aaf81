// view.browser: `handsplat view` in a real browser. Serves a short reconstruction (cli.reconstruct_short's
// output), opens the page in headless Chromium with software WebGL (SwiftShader), and for two frames
// screenshots the 3D view at the input camera and compares it, inside the union of the frame's masks,
// with `handsplat render` of the very Gaussians the page drew (fetched from the server, written as a
// 3DGS PLY), and that render with the reconstruction's own render of the frame (training's posing).
// Then the meshes and another stage must draw too, and the server must stop on SIGINT. Fails on any
// console error, page error or failed request. Exit 77 (skipped) without Chromium or the npm packages,
// a failure under CI=true. Environment: HANDSPLAT_BINARY, HANDSPLAT_SOURCE_DIR, HANDSPLAT_VIEW_RUN,
// HANDSPLAT_WORK_DIR; HANDSPLAT_CHROMIUM overrides /usr/bin/chromium.

import { execFile, spawn } from "node:child_process";
import fs from "node:fs";
import path from "node:path";
import readline from "node:readline";
import { promisify } from "node:util";

// Spark in Chromium's SwiftShader and the engine's tile rasterizer differ in the order within a pixel
// (splats sorted once per view vs per tile), the footprint cut (a 3.33 σ ellipse vs α >= 1/255
// exactly), the 0.99 opacity cap and float rounding. Inside the masks that measured 51-52 dB on this
// short run and 48 dB on the bundled sample's fast-profile output; a projection half a pixel off gave
// 36-40 dB here (32 dB on the sample), Spark without the engine's 0.3 px² blur 37-38 dB (27 dB), and
// another frame's render 15-18 dB (docs/viewer.md).
const MIN_BROWSER_PSNR_DB = 45;
// The .splat records quantize colour, opacity and rotation to 8 bits; `handsplat render` of them
// against the reconstruction's render from the float Gaussians measured 60 dB here, 57 dB on the sample.
const MIN_FORMAT_PSNR_DB = 50;
// A screenshot must match its own frame's render by at least this much more than another frame's.
const MIN_FRAME_MARGIN_DB = 8;
const FRAMES = [1, 6];

function skip(why) {
  if (process.env.CI === "true") {
    console.error(`FAIL: ${why}, and CI=true: tools/setup.sh installs it`);
    process.exit(1);
  }
  console.log(`SKIPPED: ${why} (tools/setup.sh installs it)`);
  process.exit(77);
}

const env = (name) => {
  const v = process.env[name];
  if (!v) throw new Error(`${name} is not set (ctest sets it)`);
  return v;
};
const binary = env("HANDSPLAT_BINARY");
const run = env("HANDSPLAT_VIEW_RUN");
const work = env("HANDSPLAT_WORK_DIR");
const source = env("HANDSPLAT_SOURCE_DIR");
const chromiumPath = process.env.HANDSPLAT_CHROMIUM || "/usr/bin/chromium";
if (!fs.existsSync(chromiumPath)) skip(`${chromiumPath} is missing (Debian package chromium)`);
const playwrightEntry = path.join(source, "viewer/node_modules/playwright-core/index.mjs");
if (!fs.existsSync(playwrightEntry)) skip(`${playwrightEntry} is missing (npm ci in viewer/)`);
const { chromium } = await import(playwrightEntry);
fs.mkdirSync(work, { recursive: true });

const failures = [];
const started = Date.now();
const check = (ok, what) => {
  console.log(`${ok ? "ok  " : "FAIL"} ${what} [${((Date.now() - started) / 1000).toFixed(1)} s]`);
  if (!ok) failures.push(what);
};

// The server, on a free port; its first line with a URL says it is up.
const server = spawn(binary, ["view", run, "--port", "0"], { stdio: ["ignore", "pipe", "inherit"] });
const serverExit = new Promise((resolve) => server.on("exit", (code, signal) => resolve({ code, signal })));
const base = await new Promise((resolve, reject) => {
  const lines = readline.createInterface({ input: server.stdout });
  lines.on("line", (line) => {
    console.log(`server: ${line}`);
    const m = line.match(/http:\/\/[^/\s]+\//);
    if (m) resolve(m[0]);
  });
  server.on("exit", (code) => reject(new Error(`handsplat view exited with ${code} before listening`)));
  setTimeout(() => reject(new Error("handsplat view printed no URL within 30 s")), 30000);
});

async function get(url) {
  const res = await fetch(new URL(url, base));
  if (!res.ok) throw new Error(`${url}: ${res.status} ${await res.text()}`);
  return res;
}

// .splat records (docs/viewer.md) to a 3DGS PLY with SH degree 0, the format `handsplat render` reads.
function splatToPly(buffers) {
  const records = buffers.flatMap((b) => Array.from({ length: b.byteLength / 32 }, (_, i) => new DataView(b, i * 32, 32)));
  const props = ["x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1", "scale_2",
                 "rot_0", "rot_1", "rot_2", "rot_3"];
  const header = `ply\nformat binary_little_endian 1.0\nelement vertex ${records.length}\n` +
    props.map((p) => `property float ${p}\n`).join("") + "end_header\n";
  const body = Buffer.alloc(records.length * props.length * 4);
  const C0 = 0.28209479177387814;
  records.forEach((r, i) => {
    const o = Math.min(Math.max(r.getUint8(27) / 255, 1e-6), 1 - 1e-6);
    const values = [r.getFloat32(0, true), r.getFloat32(4, true), r.getFloat32(8, true),
      ...[24, 25, 26].map((k) => (r.getUint8(k) / 255 - 0.5) / C0), Math.log(o / (1 - o)),
      ...[12, 16, 20].map((k) => Math.log(r.getFloat32(k, true))),
      ...[28, 29, 30, 31].map((k) => (r.getUint8(k) - 128) / 128)];
    values.forEach((v, k) => body.writeFloatLE(v, (i * props.length + k) * 4));
  });
  return Buffer.concat([Buffer.from(header, "latin1"), body]);
}

const pngDataUrl = (bytes) => `data:image/png;base64,${Buffer.from(bytes).toString("base64")}`;

const browser = await chromium.launch({
  executablePath: chromiumPath,
  args: ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--force-color-profile=srgb"],
});
try {
  const page = await browser.newPage({ viewport: { width: 1200, height: 900 }, deviceScaleFactor: 1 });
  page.on("console", (m) => {
    if (m.type() === "error") check(false, `no console error (got: ${m.text()})`);
  });
  page.on("pageerror", (e) => check(false, `no page error (got: ${e.message})`));
  // ERR_ABORTED is the page's own doing: a frame's picture replaced before it loaded (play, the slider).
  page.on("requestfailed", (r) => {
    if (r.failure()?.errorText !== "net::ERR_ABORTED") check(false, `no failed request (got: ${r.url()} ${r.failure()?.errorText})`);
  });
  page.on("response", (r) => {
    if (r.status() >= 400) check(false, `no refused request (got: ${r.url()} ${r.status()})`);
  });

  const info = await (await get("/api/scene")).json();
  const { width, height } = info.camera;
  const stage = info.stages[info.stages.length - 1];
  const drawn = (frame, stageName, mode) =>
    page.waitForFunction((k) => document.body.dataset.drawn === k, `frame ${frame}, ${stageName}, ${mode}`,
                         { timeout: 20000 });
  await page.goto(`${base}?zoom=1`);
  await drawn(0, stage, "gaussians");

  // PSNR of two PNGs inside a mask PNG, decoded by the browser without colour conversion.
  const psnr = (a, b, mask) =>
    page.evaluate(async ([a, b, mask]) => {
      const pixels = async (src) => {
        const bitmap = await createImageBitmap(await (await fetch(src)).blob(),
                                               { colorSpaceConversion: "none", premultiplyAlpha: "none" });
        const ctx = new OffscreenCanvas(bitmap.width, bitmap.height).getContext("2d");
        ctx.drawImage(bitmap, 0, 0);
        return ctx.getImageData(0, 0, bitmap.width, bitmap.height);
      };
      const [p, q, m] = await Promise.all([pixels(a), pixels(b), pixels(mask)]);
      if (p.width !== q.width || p.height !== q.height || p.width !== m.width || p.height !== m.height)
        return { error: `sizes ${p.width}x${p.height}, ${q.width}x${q.height}, mask ${m.width}x${m.height}` };
      let se = 0, n = 0;
      for (let i = 0; i < m.width * m.height; ++i) {
        if (m.data[i * 4] < 128) continue;
        for (let c = 0; c < 3; ++c) se += ((p.data[i * 4 + c] - q.data[i * 4 + c]) / 255) ** 2;
        n += 3;
      }
      return { db: n === 0 ? null : se === 0 ? Infinity : 10 * Math.log10(n / se), pixels: n / 3 };
    }, [a, b, mask]);

  const cameraFile = path.join(work, "camera.json");
  const rows = (m) => [0, 1, 2, 3].map((r) => m.slice(r * 4, r * 4 + 4));
  fs.writeFileSync(cameraFile, JSON.stringify({ ...info.camera, world_to_camera: rows(info.camera.world_to_camera) }));

  const shots = {}, renders = {};
  for (const frame of FRAMES) {
    await page.evaluate((f) => {
      const slider = document.getElementById("frame");
      slider.value = String(f);
      slider.dispatchEvent(new Event("input"));
    }, frame);
    await drawn(frame, stage, "gaussians");
    const box = await page.locator("#view3d canvas").boundingBox();
    const shot = await page.screenshot({ clip: { x: box.x, y: box.y, width, height } });
    fs.writeFileSync(path.join(work, `browser_${frame}.png`), shot);
    shots[frame] = pngDataUrl(shot);

    const splats = await Promise.all(info.agents.map(async (a) =>
      (await get(`/api/frames/${frame}/${stage}/${a}.splat`)).arrayBuffer()));
    const ply = path.join(work, `posed_${frame}.ply`), png = path.join(work, `render_${frame}.png`);
    fs.writeFileSync(ply, splatToPly(splats));
    // Rendered while the page moves on to the next frame.
    renders[frame] = promisify(execFile)(binary, ["render", ply, "--camera", cameraFile, "--out",
                                                  path.join(work, `render_${frame}.exr`), "--png", png])
      .then(() => pngDataUrl(fs.readFileSync(png)));
  }
  for (const frame of FRAMES) renders[frame] = await renders[frame];
  for (const frame of FRAMES) {
    const mask = `${base}api/frames/${frame}/mask.png`;
    const own = await psnr(shots[frame], renders[frame], mask);
    check(own.db >= MIN_BROWSER_PSNR_DB,
          `frame ${frame}: browser vs handsplat render ${own.db?.toFixed(2)} dB over ${own.pixels} mask pixels ` +
          `(>= ${MIN_BROWSER_PSNR_DB})${own.error ? ` ${own.error}` : ""}`);
    const other = FRAMES.find((f) => f !== frame);
    const wrong = await psnr(shots[frame], renders[other], mask);
    check(own.db - wrong.db >= MIN_FRAME_MARGIN_DB,
          `frame ${frame}: against frame ${other}'s render ${wrong.db?.toFixed(2)} dB, ` +
          `${MIN_FRAME_MARGIN_DB} dB or more below its own`);
    const stem = String(info.frames[frame]).padStart(6, "0");
    const trained = await psnr(renders[frame], `${base}files/renders/input/${stem}.png`, mask);
    check(trained.db >= MIN_FORMAT_PSNR_DB,
          `frame ${frame}: served Gaussians vs the reconstruction's render ${trained.db?.toFixed(2)} dB ` +
          `(>= ${MIN_FORMAT_PSNR_DB})`);
  }

  // Orbiting moves the view; the button brings back the input camera's, pixel for pixel.
  const nextFrames = () => page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  const canvasShot = async () => {
    await nextFrames();
    const box = await page.locator("#view3d canvas").boundingBox();
    return pngDataUrl(await page.screenshot({ clip: { x: box.x, y: box.y, width, height } }));
  };
  const last = FRAMES[FRAMES.length - 1], lastMask = `${base}api/frames/${last}/mask.png`;
  const box = await page.locator("#view3d canvas").boundingBox();
  await page.mouse.move(box.x + width / 2, box.y + height / 2);
  await page.mouse.down();
  await page.mouse.move(box.x + width / 2 - 20, box.y + height / 2 - 8, { steps: 4 });
  await page.mouse.up();
  const orbited = await psnr(await canvasShot(), shots[last], lastMask);
  await page.click("#home");
  const home = await psnr(await canvasShot(), shots[last], lastMask);
  // Back home, three.js's lookAt rebuilds the orientation from position and target (float rounding)
  // and Spark sorts again: 58 dB measured, against 13 dB orbited.
  check(orbited.db < MIN_BROWSER_PSNR_DB && home.db >= 50,
        `orbiting changes the view (${orbited.db.toFixed(2)} dB) and the button restores it (${home.db.toFixed(2)} dB)`);

  // Hiding every agent leaves the view black. On two loaded cores the redraw can land after the two
  // animation frames canvasShot waits (a fresh-clone run once read 129 there, then black on rerun), so
  // the view gets up to 5 s to go black, and must.
  for (const a of info.agents) await page.uncheck(`#agent-${a}`);
  const brightest = (src) =>
    page.evaluate(async (src) => {
      const bitmap = await createImageBitmap(await (await fetch(src)).blob());
      const ctx = new OffscreenCanvas(bitmap.width, bitmap.height).getContext("2d");
      ctx.drawImage(bitmap, 0, 0);
      return Math.max(...ctx.getImageData(0, 0, bitmap.width, bitmap.height).data.filter((_, i) => i % 4 !== 3));
    }, src);
  let black = await brightest(await canvasShot());
  for (const start = Date.now(); black !== 0 && Date.now() - start < 5000;) black = await brightest(await canvasShot());
  check(black === 0, `with every agent hidden the view is black (brightest value ${black})`);
  for (const a of info.agents) await page.check(`#agent-${a}`);

  // Play steps through the frames.
  await page.click("#play");
  await drawn((last + 1) % info.frames.length, stage, "gaussians");
  await page.click("#play");
  check(true, "play advanced to the next frame");
  const now = await page.evaluate(() => Number(document.getElementById("frame").value));

  // The other modes draw as well: the meshes, then the initial estimate.
  await page.check("#meshes");
  await drawn(now, stage, "meshes");
  await page.screenshot({ path: path.join(work, "page_meshes.png") });
  await page.uncheck("#meshes");
  await page.selectOption("#stage", "initial");
  await drawn(now, "initial", "gaussians");
  check(true, "meshes and the initial stage drew");
} finally {
  await browser.close();
}

server.kill("SIGINT");
const exit = await Promise.race([serverExit, new Promise((r) => setTimeout(() => r({ timeout: true }), 10000))]);
check(exit.code === 0, `the server stops on SIGINT with exit code 0 (got ${JSON.stringify(exit)})`);
if (exit.timeout) server.kill("SIGKILL");

console.log(failures.length ? `${failures.length} check(s) failed` : "all checks passed");
process.exit(failures.length ? 1 : 0);
