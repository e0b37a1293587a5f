// Static HTTP server that answers Range requests (Foxglove's remote-file source needs them).
// Routes: /studio/* -> @foxglove/studio-base/assets, /react/* -> react & react-dom UMD builds,
// /index.html, /log.mcap -> the given MCAP, /layout.json -> the given layout (the returned
// `files` map can point them elsewhere between page loads).
import { createServer } from "node:http";
import { createReadStream, statSync } from "node:fs";
import { dirname, extname, join, normalize } from "node:path";
import { fileURLToPath } from "node:url";
import { createRequire } from "node:module";

const here = dirname(fileURLToPath(import.meta.url));
const require = createRequire(import.meta.url);
const pkgDir = (name) => dirname(require.resolve(`${name}/package.json`));

const TYPES = { ".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
  ".json": "application/json", ".wasm": "application/wasm", ".png": "image/png",
  ".ttf": "font/ttf", ".mcap": "application/octet-stream" };

export function startServer({ mcapPath, layoutPath, port = 0, log = () => {} }) {
  const roots = {
    "/studio/": join(pkgDir("@foxglove/studio-base"), "assets"),
  };
  const files = {
    "/": join(here, "index.html"),
    "/index.html": join(here, "index.html"),
    "/boot.js": join(here, "boot.js"),
    "/react/react.js": join(pkgDir("react"), "umd", "react.production.min.js"),
    "/react/react-dom.js": join(pkgDir("react-dom"), "umd", "react-dom.production.min.js"),
    "/log.mcap": mcapPath,
    "/layout.json": layoutPath,
  };
  const requests = [];
  const server = createServer((req, res) => {
    const url = new URL(req.url, "http://x");
    let file = files[url.pathname];
    if (!file) {
      for (const [prefix, dir] of Object.entries(roots)) {
        if (url.pathname.startsWith(prefix)) {
          const rel = normalize(decodeURIComponent(url.pathname.slice(prefix.length)));
          if (!rel.startsWith("..")) file = join(dir, rel);
        }
      }
    }
    let st;
    try { st = file && statSync(file); } catch { st = undefined; }
    if (!st || !st.isFile()) {
      requests.push({ path: url.pathname, status: 404 });
      res.writeHead(404, { "Content-Type": "text/plain" }).end("not found");
      return;
    }
    const headers = { "Content-Type": TYPES[extname(file)] ?? "application/octet-stream",
      "Accept-Ranges": "bytes", "Cache-Control": "no-store" };
    let start = 0, end = st.size - 1, status = 200;
    const range = req.headers.range;
    if (range) {
      const m = /^bytes=(\d*)-(\d*)$/.exec(range.trim());
      if (!m || (m[1] === "" && m[2] === "")) {
        res.writeHead(416, { "Content-Range": `bytes */${st.size}` }).end();
        return;
      }
      if (m[1] === "") { start = Math.max(0, st.size - Number(m[2])); }
      else { start = Number(m[1]); if (m[2] !== "") end = Math.min(end, Number(m[2])); }
      if (start > end || start >= st.size) {
        res.writeHead(416, { "Content-Range": `bytes */${st.size}` }).end();
        return;
      }
      status = 206;
      headers["Content-Range"] = `bytes ${start}-${end}/${st.size}`;
    }
    headers["Content-Length"] = String(end - start + 1);
    requests.push({ path: url.pathname, status, range: range ?? null });
    log(`${req.method} ${url.pathname} ${status} ${range ?? ""}`);
    res.writeHead(status, headers);
    if (req.method === "HEAD" || end < start) { res.end(); return; }
    createReadStream(file, { start, end }).pipe(res);
  });
  return new Promise((resolve) => {
    server.listen(port, "127.0.0.1", () => resolve({ server, port: server.address().port, requests, files }));
  });
}
