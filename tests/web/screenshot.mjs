// Screenshots of the Rerun web viewer, through the Chrome DevTools protocol (puppeteer-core).
// usage: node screenshot.mjs CHROMIUM URL OUT_DIR WIDTH HEIGHT TAB_X TAB_Y
// Writes OUT_DIR/tab0.png (the viewer once the test says it has drawn: see below), then clicks (TAB_X, TAB_Y) - the second
// event's tab - and writes OUT_DIR/tab1.png. Prints one JSON line of what it did.
import puppeteer from "puppeteer-core";

const [chromium, url, outDir, w, h, tabX, tabY] = process.argv.slice(2);
const width = Number(w), height = Number(h);
const browser = await puppeteer.launch({
  executablePath: chromium,
  headless: true,
  args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
         `--window-size=${width},${height}`],
  defaultViewport: { width, height },
});
const log = [];
try {
  const page = await browser.newPage();
  page.on("console", (m) => { if (m.type() === "error") log.push(m.text().slice(0, 200)); });
  await page.goto(url, { waitUntil: "networkidle2", timeout: 60000 });
  await page.waitForSelector("canvas", { timeout: 60000 });
  // the viewer is a WebAssembly app drawing into a canvas: it loads the wasm, connects to the
  // data server and draws the recording as it arrives (slower on a loaded machine). A shot every
  // 2 s (OUT_DIR/wait<k>.png) until the test, which looks at them, writes OUT_DIR/ready, or 120 s
  const fs = await import("node:fs");
  const t0 = Date.now();
  for (let k = 0; !fs.existsSync(`${outDir}/ready`) && Date.now() - t0 < 120000; k++) {
    await new Promise((r) => setTimeout(r, 2000));
    await page.screenshot({ path: `${outDir}/wait${k}.part.png` });
    fs.renameSync(`${outDir}/wait${k}.part.png`, `${outDir}/wait${k}.png`);
  }
  await page.screenshot({ path: `${outDir}/tab0.png` });
  await page.mouse.click(Number(tabX), Number(tabY));
  await new Promise((r) => setTimeout(r, 4000));
  await page.screenshot({ path: `${outDir}/tab1.png` });
  console.log(JSON.stringify({ ok: true, errors: log.slice(0, 5) }));
} finally {
  await browser.close();
}
