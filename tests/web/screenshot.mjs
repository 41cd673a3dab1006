// Screenshots of the Rerun web viewer, through the Chrome DevTools protocol (puppeteer-core).
// usage: node screenshot.mjs CHROMIUM URL OUT_DIR WIDTH HEIGHT TAB_X TAB_Y [SCALE]
// The viewer is a WebAssembly app drawing into a canvas: it loads the wasm, connects to the data
// server and draws the recording as it arrives (slower on a loaded machine). So the test, not a
// fixed wait, says when a picture is ready: this script takes a shot a second after the last
// (OUT_DIR/wait<k>.png) and waits for the test's verdict on it (OUT_DIR/wait<k>.verdict, "yes" or
// "no"); the first "yes" is OUT_DIR/tab0.png. Then it clicks (TAB_X, TAB_Y) - the second event's
// tab - and does the same with OUT_DIR/click<k>.png until the test says the tab has switched:
// OUT_DIR/tab1.png (clicking again every fifth shot). A software-rendered shot takes seconds on a loaded machine: none is wasted.
// Prints one JSON line of what it did.
import fs from "node:fs";
import puppeteer from "puppeteer-core";

const [chromium, url, outDir, w, h, tabX, tabY, scale = "1"] = process.argv.slice(2);
const width = Number(w), height = Number(h);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const t0 = Date.now(), times = {};
// --no-wasm-tier-up: the viewer's WebAssembly (tens of MB) stays with V8's baseline compiler; the
// optimising tier recompiled all of it in the background, ~10 s of both cores here, for a page that
// draws two pictures (measured: the whole test 32-41 s -> 22-28 s, the first shot already drawn).
// WebGL through ANGLE on Mesa's llvmpipe (EGL, libegl-mesa0) where it is installed: it drew the same
// pictures with 7.8 s of the GPU process's CPU against 18.6 s on chromium's own SwiftShader (the whole
// test: 33 -> 25 s of CPU, 19.5 -> 15.5 s). Where it is not, WebGL2 is missing and SwiftShader draws.
const GL = { llvmpipe: ["--use-angle=gl-egl"], swiftshader: ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"] };
const launch = (gl) => puppeteer.launch({
  executablePath: chromium,
  headless: true,
  args: ["--no-sandbox", "--js-flags=--no-wasm-tier-up", ...GL[gl], "--ignore-gpu-blocklist", `--window-size=${width},${height}`],
  defaultViewport: { width, height, deviceScaleFactor: Number(scale) },
});
const renderer = async (browser) => (await browser.pages())[0].evaluate(() => {
  const gl = document.createElement("canvas").getContext("webgl2");
  return gl ? gl.getParameter(gl.getExtension("WEBGL_debug_renderer_info").UNMASKED_RENDERER_WEBGL) : null;
});
let browser = await launch("llvmpipe");
let drawnBy = await renderer(browser);
if (!drawnBy) {
  await browser.close();
  browser = await launch("swiftshader");
  drawnBy = await renderer(browser);
}
times.launched = Date.now() - t0;
const log = [];
try {
  const page = (await browser.pages())[0];
  page.on("console", (m) => { if (m.type() === "error") log.push(m.text().slice(0, 200)); });
  await page.goto(url, { waitUntil: "networkidle2", timeout: 60000 });
  times.loaded = Date.now() - t0;
  await page.waitForSelector("canvas", { timeout: 60000 });
  times.canvas = Date.now() - t0;
  // shots PREFIX<k>.png until the test's verdict on one is "yes" (at most 150 s); returns its path
  // again(k): what to do before shot k (the click: once, and again every fifth shot, for a click
  // the viewer lost - on a loaded machine it came before the tab bar was laid out, or the blueprint
  // arriving after it put the first tab back; clicking a selected tab changes nothing)
  const judged = async (prefix, again = async () => {}) => {
    const t0 = Date.now();
    for (let k = 0; Date.now() - t0 < 150000; k++) {
      await again(k);
      await sleep(1000);
      const shot = `${outDir}/${prefix}${k}.png`;
      const s0 = Date.now() - t0;
      await page.screenshot({ path: `${shot}.part.png` });
      (times.shots ??= []).push([s0, Date.now() - t0]);
      fs.renameSync(`${shot}.part.png`, shot);
      const verdict = `${outDir}/${prefix}${k}.verdict`;
      while (!fs.existsSync(verdict) && Date.now() - t0 < 150000) await sleep(50);
      if (fs.existsSync(verdict) && fs.readFileSync(verdict, "utf8") === "yes") return shot;
    }
    throw new Error(`no ${prefix} shot the test accepted in 150 s`);
  };
  fs.copyFileSync(await judged("wait"), `${outDir}/tab0.png`);
  times.tab0 = Date.now() - t0;
  const click = async (k) => {
    if (k % 5 === 0) {
      await page.mouse.click(Number(tabX), Number(tabY));
      (times.clicks ??= []).push(Date.now() - t0);
    }
  };
  fs.copyFileSync(await judged("click", click), `${outDir}/tab1.png`);
  times.tab1 = Date.now() - t0;
  console.log(JSON.stringify({ ok: true, webgl: drawnBy, ms: times, errors: log.slice(0, 5) }));
} finally {
  await browser.close();
}
