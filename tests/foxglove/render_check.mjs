// Opens MCAP logs in Foxglove Studio 1.48 (the prebuilt web bundle of @foxglove/studio-base),
// each with its layout, in headless Chromium (one browser for all), and reports what the app
// shows as JSON:
//   node render_check.mjs <jobs.json> <out dir>
// jobs.json: [{"name": ..., "mcap": <file>, "layout": <file>, "times": [<RFC3339 time>, ...]}, ...].
// One page load per job and time (the remote-file source with ?time=...). Per load: player
// problems, page errors, error snackbars, crashed panels, the topic list, each Plot panel's
// data (its own "Download plot data as CSV": per series the point count, value and x range; at
// a job's first time only),
// the Log panel's text, pixel statistics of the 3D panel's canvas, and the seconds from the page
// load to the app booted (boot_s), the file open (open_s, its summary read), the first plot
// point (first_plot_s, at a job's first time) and the end (seconds). Screenshots go to <out dir>
// as <name>-<k>.png (the app) and <name>-3d-<k>.png. The chromium binary: $CHROMIUM or
// /usr/bin/chromium.
import { writeFileSync, readFileSync } from "node:fs";
import { join } from "node:path";
import { chromium } from "playwright-core";
import { startServer } from "./server.mjs";

const [jobsPath, outDir] = process.argv.slice(2);
if (!outDir) throw new Error("usage: render_check.mjs <jobs.json> <out dir>");
const jobs = JSON.parse(readFileSync(jobsPath, "utf8"));

const { server, port, requests, files } = await startServer({ mcapPath: jobs[0].mcap, layoutPath: jobs[0].layout });
const base = `http://127.0.0.1:${port}`;
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium", headless: true,
  args: ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--no-first-run", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
    "--disable-dev-shm-usage"],
});
const result = { base, loads: [], jobs: {} };
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function until(what, fn, timeoutMs = 60000, everyMs = 500) {
  const t0 = Date.now();
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() - t0 > timeoutMs) throw new Error(`timed out waiting for ${what}`);
    await sleep(everyMs);
  }
}

// The tile (mosaic window) of the panel whose toolbar shows `title`.
function tile(page, title) {
  return page.locator(".mosaic-window").filter({ has: page.getByText(title, { exact: true }) }).first();
}

async function plotData(page, title) {
  const t = tile(page, title);
  const [download] = await Promise.all([
    page.waitForEvent("download", { timeout: 20000 }),
    t.locator('[title="Download plot data as CSV"]').click(),
  ]);
  const text = readFileSync(await download.path(), "utf8");
  const series = {};
  for (const line of text.split("\n").slice(1)) {
    if (!line) continue;
    const cols = line.split(",");
    const value = Number(cols[cols.length - 1]);
    const label = cols.slice(3, cols.length - 1).join(",");
    const x = Number(cols[0]);
    const s = (series[label] ??= { count: 0, finite: 0, min: Infinity, max: -Infinity, xmin: Infinity, xmax: -Infinity });
    s.count += 1;
    if (Number.isFinite(value)) {
      s.finite += 1; s.min = Math.min(s.min, value); s.max = Math.max(s.max, value);
    }
    if (Number.isFinite(x)) { s.xmin = Math.min(s.xmin, x); s.xmax = Math.max(s.xmax, x); }
  }
  return series;
}

// Pixel statistics of a PNG (decoded in the page): per target colour, how many pixels have a
// hue within tol degrees (saturation and value above a floor), and their centroid.
async function pixelStats(page, png, targets) {
  return await page.evaluate(async ({ b64, targets }) => {
    const img = await createImageBitmap(await (await fetch(`data:image/png;base64,${b64}`)).blob());
    const c = new OffscreenCanvas(img.width, img.height);
    const g = c.getContext("2d");
    g.drawImage(img, 0, 0);
    const d = g.getImageData(0, 0, img.width, img.height).data;
    const hsv = (r, g_, b) => {
      const mx = Math.max(r, g_, b), mn = Math.min(r, g_, b), df = mx - mn;
      let h = 0;
      if (df > 0) h = mx === r ? ((g_ - b) / df) % 6 : mx === g_ ? (b - r) / df + 2 : (r - g_) / df + 4;
      return [(h * 60 + 360) % 360, mx === 0 ? 0 : df / mx, mx];
    };
    const out = Object.fromEntries(Object.entries(targets).map(([k, t]) => [k, { ...t, hue: hsv(...t.rgb)[0], count: 0, sx: 0, sy: 0,
      mask: new Uint8Array(img.width * img.height) }]));
    let background = 0, counted = 0;
    const bg = [d[0], d[1], d[2]];
    for (let y = 0; y < img.height; y++) {
      for (let x = 0; x < img.width; x++) {
        const i = 4 * (y * img.width + x);
        const r = d[i] / 255, gg = d[i + 1] / 255, b = d[i + 2] / 255;
        counted++;
        if (Math.abs(d[i] - bg[0]) + Math.abs(d[i + 1] - bg[1]) + Math.abs(d[i + 2] - bg[2]) < 12) background++;
        const [h, s, v] = hsv(r, gg, b);
        if (s < 0.45 || v < 0.25) continue;
        for (const o of Object.values(out)) {
          const dh = Math.min(Math.abs(h - o.hue), 360 - Math.abs(h - o.hue));
          if (dh <= o.tol) { o.count++; o.sx += x; o.sy += y; o.mask[y * img.width + x] = 1; }
        }
      }
    }
    // A target with away_from: its pixels with no pixel of that target within `radius` px (a
    // square window), e.g. the traced path's pixels off the reference's band.
    for (const o of Object.values(out)) {
      if (!o.away_from) continue;
      const other = out[o.away_from].mask, r = o.radius;
      o.away = 0;
      for (let y = 0; y < img.height; y++) {
        for (let x = 0; x < img.width; x++) {
          if (!o.mask[y * img.width + x]) continue;
          let near = false;
          for (let yy = Math.max(0, y - r); yy <= Math.min(img.height - 1, y + r) && !near; yy++) {
            for (let xx = Math.max(0, x - r); xx <= Math.min(img.width - 1, x + r); xx++) {
              if (other[yy * img.width + xx]) { near = true; break; }
            }
          }
          if (!near) o.away++;
        }
      }
    }
    for (const o of Object.values(out)) {
      o.cx = o.count ? o.sx / o.count : null; o.cy = o.count ? o.sy / o.count : null;
      delete o.sx; delete o.sy; delete o.mask;
    }
    return { width: img.width, height: img.height, background_fraction: background / counted, colors: out };
  }, { b64: png.toString("base64"), targets });
}

const LINK_COLORS = {   // foxglove_scene.LINK_COLORS for link1..link4 (hue tolerance in degrees)
  link1: { rgb: [0.25, 0.55, 0.95], tol: 8 }, link2: { rgb: [0.95, 0.55, 0.2], tol: 6 },
  link3: { rgb: [0.3, 0.8, 0.45], tol: 6 }, link4: { rgb: [0.85, 0.3, 0.75], tol: 10 },
  contact: { rgb: [0.1, 0.85, 0.95], tol: 6 },   // foxglove_scene.CONTACT_COLOR, the /scene/contact arrow
  reference: { rgb: [0.2, 0.85, 0.3], tol: 5 },   // logbook.REFERENCE_COLOR, the reference band (/scene/reference)
  // logbook.PATH_COLOR, the traced path (/scene/path, /scene/path_history); away: its pixels more
  // than 4 px from the reference's band
  path: { rgb: [0.95, 0.15, 0.15], tol: 6, away_from: "reference", radius: 4 },
  error: { rgb: [0.5, 0.1, 1.0], tol: 8 },        // logbook.ERROR_COLOR, the error x10 (/scene/error)
};

try {
 for (const job of jobs) {
  const layout = JSON.parse(readFileSync(job.layout, "utf8"));
  const plotIds = Object.keys(layout.configById).filter((id) => id.startsWith("Plot!"));
  const threeDId = Object.keys(layout.configById).find((id) => id.startsWith("3D!"));
  const logId = Object.keys(layout.configById).find((id) => id.startsWith("RosOut!"));
  files["/log.mcap"] = job.mcap;
  files["/layout.json"] = job.layout;
  result.jobs[job.name] = [];
  for (const [k, time] of job.times.entries()) {
    const page = await browser.newPage({ viewport: { width: 1600, height: 1000 }, acceptDownloads: true });
    const load = { job: job.name, time, console: [], page_errors: [], player_problems: [] };
    page.on("console", (m) => {
      const text = m.text();
      if (text.startsWith("Player problem")) load.player_problems.push(text.slice(0, 500));
      if (m.type() === "error" || m.type() === "warning") load.console.push(`[${m.type()}] ${text.slice(0, 300)}`);
    });
    page.on("pageerror", (e) => load.page_errors.push(String(e.stack || e).slice(0, 1000)));
    const url = `${base}/index.html?ds=remote-file&ds.url=${encodeURIComponent(base + "/log.mcap")}`
      + `&layoutId=cycle-runner&time=${encodeURIComponent(time)}`;
    // the 3D panel's one-time "Open settings" hint would cover the scene in the screenshots:
    // the user profile says it was shown
    await page.addInitScript(() => localStorage.setItem("studio.profile-data",
      JSON.stringify({ onboarding: { settingsTooltipShownForPanelTypes: ["3D"] } })));
    const t0 = Date.now();
    await page.goto(url, { timeout: 120000 });
    load.boot = await until("the app to boot", () => page.evaluate(() => window.__boot?.stage !== "start" && window.__boot));
    if (load.boot.stage !== "rendered") throw new Error(`boot failed: ${load.boot.error}`);
    // the file is open once the data source sidebar shows its end time
    load.boot_s = (Date.now() - t0) / 1000;
    await until("the data source to open", () => page.getByText("END TIME", { exact: false }).count());
    load.open_s = (Date.now() - t0) / 1000;
    await until("the topic list", async () => (await page.locator("li").filter({ hasText: job.first_topic }).count()) > 0);
    // Every plot's series filled up: the CSV's point counts stop growing (block loading done).
    // The plots show the whole file, the same at any time: read at a job's first time only.
    let plots = {};
    if (k === 0) await until("plot data to finish loading", async () => {
      const now = {};
      for (const id of plotIds) now[id] = await plotData(page, layout.configById[id].foxglovePanelTitle);
      const total = (p) => Object.values(p).flatMap((s) => Object.values(s)).reduce((a, s) => a + s.count, 0);
      const done = total(now) > 0 && total(now) === total(plots);
      // the first poll with a point in some plot: the time to the first plot line (to the 2 s
      // polling and the CSV downloads' time)
      if (total(now) > 0 && load.first_plot_s === undefined) load.first_plot_s = (Date.now() - t0) / 1000;
      if (process.env.RENDER_DEBUG) console.error(job.name, total(now), new Date().toISOString());
      plots = now;
      return done;
    }, 400000, 2000);
    load.plots = Object.fromEntries(plotIds.map((id) => [id, {
      title: layout.configById[id].foxglovePanelTitle, legend: [], series: plots[id] ?? {} }]));
    for (const id of k === 0 ? plotIds : []) {
      const t = tile(page, load.plots[id].title);
      load.plots[id].legend = await t.evaluate((el, labels) =>
        labels.filter((l) => [...el.querySelectorAll("*")].some((n) => n.childElementCount === 0 && n.textContent.trim() === l)),
        layout.configById[id].paths.map((p) => p.label));
    }
    await sleep(threeDId ? 3000 : 1000);   // let the 3D panel draw the frame at `time`
    // the data source sidebar: topics, then problems
    load.topics = await page.evaluate(() => {
      const out = {};
      for (const li of document.querySelectorAll("li")) {
        const t = li.innerText.split("\n").map((s) => s.trim()).filter(Boolean);
        if (t[0]?.startsWith("/")) out[t[0]] = t[1] ?? "";
      }
      return out;
    });
    await page.getByRole("tab", { name: /Problems/ }).click();
    await sleep(500);
    load.problems_tab = await page.evaluate(() => {
      const tab = [...document.querySelectorAll('[role="tab"]')].find((e) => e.innerText.startsWith("Problems"));
      return tab ? tab.innerText.replace(/\s+/g, " ").trim() : null;
    });
    load.no_problems_text = await page.getByText("No problems found").count();
    load.snackbars = await page.evaluate(() =>
      [...document.querySelectorAll('[id^="notistack-snackbar"], .notistack-MuiContent-error, [class*="SnackbarContent"]')]
        .map((e) => e.innerText.trim()).filter(Boolean));
    load.crashed_panels = await page.getByText("encountered an unexpected error", { exact: false }).count();
    if (logId) {
      // the Log panel's tile: the one holding the log's first message
      const logTile = page.locator(".mosaic-window").filter({ hasText: job.log_contains }).first();
      load.log_text = (await logTile.count()) ? await logTile.innerText() : "";
    }
    const shot = join(outDir, `${job.name}-${k}.png`);
    await page.screenshot({ path: shot });
    load.screenshot = shot;
    if (threeDId) {
      const canvas = tile(page, layout.configById[threeDId].foxglovePanelTitle ?? "3D").locator("canvas").first();
      const png = await canvas.screenshot({ path: join(outDir, `${job.name}-3d-${k}.png`) });
      load.three_d = await pixelStats(page, png, LINK_COLORS);
      load.three_d.screenshot = join(outDir, `${job.name}-3d-${k}.png`);
    }
    load.seconds = (Date.now() - t0) / 1000;
    result.loads.push(load);
    result.jobs[job.name].push(load);
    await page.close();
  }
 }
  result.mcap_requests = requests.filter((r) => r.path === "/log.mcap").length;
  result.ranged_mcap_requests = requests.filter((r) => r.path === "/log.mcap" && r.status === 206).length;
  result.not_found = requests.filter((r) => r.status === 404).map((r) => r.path);
} finally {
  await browser.close();
  server.close();
}
writeFileSync(join(outDir, "result.json"), JSON.stringify(result, null, 1));
console.log(JSON.stringify(result, null, 1));
