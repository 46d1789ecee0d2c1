// Decodes a LAZ file with laz-perf (WASM build of a LASzip decoder) for sylva's tests and
// benchmark: the independent decoder sylva's own LAZ codec is checked against.
//   node laz_perf_decode.js decode IN.laz OUT.bin  -> raw point records to OUT.bin, JSON summary
//   node laz_perf_decode.js bench IN.laz [repeats] -> JSON with the best wall and CPU decode
//                                                     times (no output file)
// The laz-perf package comes from LAZ_PERF_NODE_MODULES (installed by lazperf_env.py).
'use strict';
const fs = require('fs');
const path = require('path');

const modules = process.env.LAZ_PERF_NODE_MODULES;
if (!modules) {
  console.error('LAZ_PERF_NODE_MODULES is not set (see tests/laz-perf/lazperf_env.py)');
  process.exit(2);
}
const { createLazPerf } = require(path.join(modules, 'laz-perf'));

async function main() {
  const [mode, input, arg] = process.argv.slice(2);
  const LazPerf = await createLazPerf();
  const file = fs.readFileSync(input);
  const filePtr = LazPerf._malloc(file.length);
  LazPerf.HEAPU8.set(file, filePtr);
  // makeSink(points, record_length) returns a function taking each record, or null.
  const decodeOnce = (makeSink) => {
    const laszip = new LazPerf.LASZip();
    laszip.open(filePtr, file.length);
    const n = laszip.getCount();
    const len = laszip.getPointLength();
    const fmt = laszip.getPointFormat();
    const sink = makeSink(n, len);
    const pointPtr = LazPerf._malloc(len);
    const cpu0 = process.cpuUsage();
    const t0 = process.hrtime.bigint();
    for (let i = 0; i < n; i++) {
      laszip.getPoint(pointPtr);
      if (sink) sink(LazPerf.HEAPU8.subarray(pointPtr, pointPtr + len), i);
    }
    const seconds = Number(process.hrtime.bigint() - t0) / 1e9;
    const cpu = process.cpuUsage(cpu0);
    const cpu_seconds = (cpu.user + cpu.system) / 1e6;
    LazPerf._free(pointPtr);
    laszip.delete();
    return { points: n, record_length: len, point_format: fmt, seconds, cpu_seconds };
  };
  if (mode === 'decode') {
    let out = null;
    const r = decodeOnce((n, len) => {
      out = Buffer.alloc(n * len);
      return (rec, i) => out.set(rec, i * len);
    });
    fs.writeFileSync(arg, out);
    console.log(JSON.stringify(r));
  } else if (mode === 'bench') {
    const repeats = arg ? parseInt(arg, 10) : 3;
    let best = null;
    for (let k = 0; k < repeats; k++) {
      const r = decodeOnce(() => null);
      if (!best || r.seconds < best.seconds) best = Object.assign({}, r, { cpu_seconds: best ? Math.min(best.cpu_seconds, r.cpu_seconds) : r.cpu_seconds });
      else best.cpu_seconds = Math.min(best.cpu_seconds, r.cpu_seconds);
    }
    console.log(JSON.stringify(best));
  } else {
    console.error('usage: laz_perf_decode.js decode IN OUT | bench IN [repeats]');
    process.exit(2);
  }
}

main().catch((e) => {
  console.error(String(e && e.stack ? e.stack : e));
  process.exit(1);
});
