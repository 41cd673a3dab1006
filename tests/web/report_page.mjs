// The batch's report.html in headless chromium (puppeteer-core): what a reviewer sees and does.
// usage: node report_page.mjs CHROMIUM FILE_URL OUT_PNG
// Prints one JSON line: the banners' text and whether they are on screen, the table's "log" column
// as shown, after a click on the "v* measured" header, after a second click, and the rows left
// visible by typing a filter.
import puppeteer from "puppeteer-core";

const [chromium, url, png] = process.argv.slice(2);
const browser = await puppeteer.launch({ executablePath: chromium, headless: true, args: ["--no-sandbox"],
  defaultViewport: { width: 1280, height: 900 } });
try {
  const page = await browser.newPage();
  await page.goto(url, { waitUntil: "load" });
  const banners = await page.$$eval(".banner", (bs) => bs.map((b) => {
    const r = b.getBoundingClientRect();
    return { text: b.textContent, shown: r.width > 0 && r.height > 0 && getComputedStyle(b).visibility !== "hidden" };
  }));
  const logs = () => page.$$eval("table.summary tbody tr", (rows) =>
    rows.filter((r) => !r.hidden).map((r) => r.cells[0].textContent));
  const header = async (name) => {
    const i = await page.$$eval("table.summary thead th", (ths, n) => ths.findIndex((t) => t.textContent === n), name);
    await (await page.$$("table.summary thead th"))[i].click();
    return i;
  };
  const before = await logs();
  const col = await header("v* measured [m/s]");
  const values = () => page.$$eval("table.summary tbody tr", (rows, c) => rows.map((r) => r.cells[c].dataset.v), col);
  const up = await values();
  await header("v* measured [m/s]");
  const down = await values();
  await page.type("#filter", "tire_stiff");
  const filtered = await logs();
  await page.screenshot({ path: png });
  console.log(JSON.stringify({ banners, before, up, down, filtered }));
} finally {
  await browser.close();
}
