// Screenshots of the Rerun web viewer, through the Chrome DevTools protocol (puppeteer-core).
// usage: node screenshot.mjs CHROMIUM URL OUT_DIR WIDTH HEIGHT TAB_X TAB_Y
// Writes OUT_DIR/tab0.png (the viewer as it opens), then clicks (TAB_X, TAB_Y) - the second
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
  // the viewer is a WebAssembly app drawing into a canvas: give it time to load the wasm,
  // connect to the data server and draw the recording
  await new Promise((r) => setTimeout(r, 15000));
  await page.screenshot({ path: `${outDir}/tab0.png` });
  await page.mouse.click(Number(tabX), Number(tabY));
  await new Promise((r) => setTimeout(r, 4000));
  await page.screenshot({ path: `${outDir}/tab1.png` });
  console.log(JSON.stringify({ ok: true, errors: log.slice(0, 5) }));
} finally {
  await browser.close();
}
