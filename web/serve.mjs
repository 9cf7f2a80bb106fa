// A small static file server for the built page (make demo; the browser test starts its own on a free port).
// Where the build left FILE.gz beside FILE and the browser takes gzip, it sends that, compressed.
//
//   node web/serve.mjs [--dir web/dist] [--port 8000] [--host 127.0.0.1]

import fs from "node:fs";
import http from "node:http";
import path from "node:path";
import { fileURLToPath } from "node:url";

const TYPES = {
  ".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8", ".mjs": "text/javascript; charset=utf-8",
  ".css": "text/css; charset=utf-8", ".json": "application/json", ".wasm": "application/wasm", ".csv": "text/csv; charset=utf-8",
  ".xml": "application/xml", ".onnx": "application/octet-stream", ".txt": "text/plain; charset=utf-8", ".png": "image/png",
  ".md": "text/markdown; charset=utf-8",
};

/** Serve `dir`; resolves to the listening http.Server. Port 0 picks a free port. */
export function serve(dir, port = 8000, host = "127.0.0.1") {
  const root = path.resolve(dir);
  if (!fs.existsSync(path.join(root, "index.html"))) {
    throw new Error(`${root} has no index.html: build the page first (node web/build.mjs, or make demo)`);
  }
  const server = http.createServer((req, res) => {
    const url = new URL(req.url, "http://x");
    let p = path.normalize(path.join(root, decodeURIComponent(url.pathname)));
    if (p !== root && !p.startsWith(root + path.sep)) {
      res.writeHead(403).end("forbidden");
      return;
    }
    if (fs.existsSync(p) && fs.statSync(p).isDirectory()) p = path.join(p, "index.html");
    const gzip = /\bgzip\b/.test(req.headers["accept-encoding"] ?? "") && fs.existsSync(`${p}.gz`) && fs.existsSync(p);
    fs.readFile(gzip ? `${p}.gz` : p, (err, body) => {
      if (err) {
        res.writeHead(404, { "content-type": "text/plain" }).end(`not found: ${url.pathname}`);
        return;
      }
      res.writeHead(200, { "content-type": TYPES[path.extname(p)] ?? "application/octet-stream", "cache-control": "no-cache",
        vary: "accept-encoding", ...(gzip ? { "content-encoding": "gzip" } : {}) });
      res.end(body);
    });
  });
  return new Promise((resolve, reject) => {
    server.once("error", reject);
    server.listen(port, host, () => resolve(server));
  });
}

if (process.argv[1] === fileURLToPath(import.meta.url)) {
  const a = process.argv.slice(2);
  const opt = (k, d) => (a.includes(k) ? a[a.indexOf(k) + 1] : d);
  const dir = opt("--dir", path.join(path.dirname(fileURLToPath(import.meta.url)), "dist"));
  const host = opt("--host", "127.0.0.1");
  try {
    const server = await serve(dir, Number(opt("--port", "8000")), host);
    const { port } = server.address();
    console.log(`Serving ${path.relative(process.cwd(), dir) || "."} at http://${host === "0.0.0.0" ? "127.0.0.1" : host}:${port}/  (Ctrl-C stops)`);
  } catch (e) {
    console.error(`web/serve.mjs: ${e.code === "EADDRINUSE" ? `port ${opt("--port", "8000")} is in use; pass PORT=<another>` : e.message}`);
    process.exit(1);
  }
}
