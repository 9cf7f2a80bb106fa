// Fetching what the page needs, with a clear message for what is missing or malformed, and a progress bar
// in bytes for the first load (about 27 MiB of content, most of it MuJoCo's and ONNX Runtime's WebAssembly).

import { ExportError } from "./deploy.js";

const $ = (id) => document.getElementById(id);
const MIB = 2 ** 20;

/**
 * The bytes still to come and those read, shown under the view while `files` load. `sizes` {path: bytes}
 * (the build's manifest.json: each file's own size; a server may send it compressed, the count is what the
 * page reads after decompression).
 */
export class Progress {
  constructor() {
    Object.assign(this, { total: 0, done: 0, files: new Map(), log: [] });
  }

  /** Expect `path` of `bytes`. */
  expect(path, bytes) {
    if (!this.files.has(path) && Number.isFinite(bytes)) {
      this.files.set(path, 0);
      this.total += bytes;
    }
  }

  add(path, n) {
    if (!this.files.has(path)) return;
    this.files.set(path, this.files.get(path) + n);
    this.done += n;
    this.show();
  }

  show(what = null) {
    const bar = $("load-progress"), text = $("load-text");
    if (!bar) return;
    $("loadbar").hidden = false;
    bar.max = Math.max(1, this.total);
    bar.value = Math.min(this.done, this.total);
    text.textContent = what ?? `loading: ${(this.done / MIB).toFixed(1)} of ${(this.total / MIB).toFixed(1)} MiB`;
    this.log.push([this.done, this.total]);
  }

  finish() {
    $("loadbar").hidden = true;
  }
}

/** fetch(url) that throws ExportError naming the url and `what` it is; bytes counted into `progress`. */
export async function fetchOk(url, what, progress = null) {
  let r;
  try {
    r = await fetch(url, { cache: "no-cache" });
  } catch (e) {
    throw new ExportError(`${url}: could not fetch ${what} (${e?.message ?? e})`);
  }
  if (!r.ok) throw new ExportError(`${url}: ${what} not found (HTTP ${r.status}); rebuild the page with \`make demo\` from a checkout that has it`);
  if (!progress || !r.body || !progress.files.has(url)) return r;
  const reader = r.body.getReader();
  const counted = new ReadableStream({
    async pull(ctl) {
      const { done, value } = await reader.read();
      if (done) ctl.close();
      else {
        progress.add(url, value.byteLength);
        ctl.enqueue(value);
      }
    },
  });
  return new Response(counted, { headers: r.headers, status: r.status });
}

export async function fetchJson(url, what, progress = null) {
  const text = await (await fetchOk(url, what, progress)).text();
  try {
    return JSON.parse(text);
  } catch (e) {
    throw new ExportError(`${url} is not valid JSON (${e.message})`);
  }
}

/**
 * MuJoCo's WebAssembly build (one ES module with the binary inside), fetched with its bytes counted, then
 * imported from memory: returns its loader (`await loader()` gives the module).
 */
export async function importCounted(url, progress) {
  const bytes = await (await fetchOk(url, "MuJoCo (WebAssembly)", progress)).arrayBuffer();  // no 11 MB string copy
  const blob = URL.createObjectURL(new Blob([bytes], { type: "text/javascript" }));
  try {
    return (await import(blob)).default;
  } finally {
    URL.revokeObjectURL(blob);
  }
}
