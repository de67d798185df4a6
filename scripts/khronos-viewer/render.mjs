// Renders glTF scenes in the Khronos glTF Sample Renderer (npm @khronosgroup/gltf-viewer)
// inside headless Chromium on SwiftShader's WebGL2, for scripts/compare-khronos.
//
//   node render.mjs JOB.json
//
// JOB.json: { "root": DIR, "scenes": [{ "model", "environment", "out", "width", "height",
// "yfov", "yaw", "pitch", "radius", "target", "tonemap", "exposure", "environmentRotation",
// "environmentIntensity", "background", "antialias" }] }; model, environment and out are
// paths under DIR. Files are served on 127.0.0.1 only, and puppeteer-core drives the system
// Chromium (CHROMIUM, default /usr/bin/chromium): nothing is downloaded.
import { readFile, writeFile } from "node:fs/promises";
import { createServer } from "node:http";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { encode } from "fast-png";
import puppeteer from "puppeteer-core";

const here = path.dirname(fileURLToPath(import.meta.url));
const viewerDist = path.join(here, "node_modules/@khronosgroup/gltf-viewer/dist");
const job = JSON.parse(await readFile(process.argv[2], "utf8"));
const root = path.resolve(job.root);

const TYPES = { ".html": "text/html", ".js": "text/javascript", ".mjs": "text/javascript",
  ".wasm": "application/wasm", ".png": "image/png", ".glb": "model/gltf-binary",
  ".gltf": "model/gltf+json", ".hdr": "application/octet-stream" };

// The sheen LUT the viewer fetches for every environment; it is read only by sheen materials,
// which no compared scene has, so a flat one stands in for the file the package leaves out.
const sheenLut = encode({ width: 4, height: 4, data: new Uint8Array(4 * 4 * 4).fill(128), channels: 4 });

function resolve(url) {
  const pathname = decodeURIComponent(new URL(url, "http://127.0.0.1").pathname);
  if (pathname === "/page.html") return path.join(here, "page.html");
  const inside = (base, rest) => {
    const file = path.resolve(base, "." + rest);
    return file.startsWith(base + path.sep) ? file : null;
  };
  if (pathname.startsWith("/viewer/")) return inside(viewerDist, pathname.slice("/viewer".length));
  if (pathname.startsWith("/files/")) return inside(root, pathname.slice("/files".length));
  return null;
}

const server = createServer(async (request, response) => {
  if (request.url === "/lut_sheen_E.png") {
    response.writeHead(200, { "content-type": "image/png" });
    response.end(sheenLut);
    return;
  }
  if (request.url === "/favicon.ico") {
    response.writeHead(204);
    response.end();
    return;
  }
  try {
    // A malformed escape throws here: a 404, not a crash.
    const file = resolve(request.url);
    if (file === null) throw new Error("outside");
    const body = await readFile(file);
    response.writeHead(200, { "content-type": TYPES[path.extname(file)] ?? "application/octet-stream" });
    response.end(body);
  } catch {
    response.writeHead(404);
    response.end();
  }
});
await new Promise((ok) => server.listen(0, "127.0.0.1", ok));
const origin = `http://127.0.0.1:${server.address().port}`;

const browser = await puppeteer.launch({
  executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
  headless: true,
  args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist", "--disable-gpu-driver-bug-workarounds"],
});
let failed = false;
try {
  const page = await browser.newPage();
  // The viewer looks for a Draco decoder at start; no compared file is Draco-compressed.
  const draco = (text) => text.includes("DracoDecoderModule is not defined");
  page.on("console", (message) => {
    if (draco(message.text())) return;
    if (message.type() === "warn") console.error(`viewer: warning: ${message.text()}`);
    // An error (a file not loaded, a shader not compiled) may leave a frame that looks
    // plausible and is wrong: it fails the run.
    if (message.type() === "error") {
      console.error(`viewer: error: ${message.text()}`);
      failed = true;
    }
  });
  page.on("pageerror", (error) => {
    if (draco(error.message)) return;
    console.error(`viewer: error: ${error.message}`);
    failed = true;
  });
  await page.goto(`${origin}/page.html`);
  await page.waitForFunction("window.pageReady === true", { timeout: 60_000 });
  for (const scene of job.scenes) {
    const started = Date.now();
    const request = { ...scene, model: `/files/${scene.model}`, environment: `/files/${scene.environment}` };
    const base64 = await page.evaluate((s) => window.renderScene(s), request);
    const data = new Uint8Array(Buffer.from(base64, "base64"));
    const out = path.resolve(root, scene.out);
    if (!out.startsWith(root + path.sep)) throw new Error(`${scene.out}: outside ${root}`);
    await writeFile(out, encode({ width: scene.width, height: scene.height, data, channels: 4 }));
    console.log(`viewer: ${scene.out} (${((Date.now() - started) / 1000).toFixed(1)} s)`);
  }
} catch (error) {
  console.error(`viewer: ${error.message}`);
  failed = true;
} finally {
  await browser.close();
  server.close();
}
process.exit(failed ? 1 : 0);
