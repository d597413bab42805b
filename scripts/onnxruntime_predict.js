// Runs an .onnx file with onnxruntime (npm onnxruntime-node): the independent
// check of fxr's exports (tests/cli_onnx.sh) and the benchmark.
// Usage: node onnxruntime_predict.js MODEL.onnx IN.f32 OUT.f32 BATCH [REPEAT]
//   IN: N x 68 x 2 float32 little-endian (an image module's: N x 1 x S x S,
//   with FXR_ORT_DIMS=1,S,S), OUT: N x K float32 (the weights). The model's
//   first input and output are fed and read, whatever their names.
//   With REPEAT, times REPEAT passes over the input and prints samples/s.
const ort = require('onnxruntime-node');
const fs = require('fs');

async function main() {
  const [model, input, output, batchArg, repeatArg] = process.argv.slice(2);
  const batch = parseInt(batchArg, 10);
  const bytes = fs.readFileSync(input);
  const x = new Float32Array(bytes.buffer, bytes.byteOffset, bytes.length / 4);
  const dims = (process.env.FXR_ORT_DIMS || '68,2').split(',').map((d) => parseInt(d, 10));
  const per = dims.reduce((a, b) => a * b, 1);
  const n = x.length / per;
  const session = await ort.InferenceSession.create(model, { intraOpNumThreads: 1, interOpNumThreads: 1 });
  const [inputName] = session.inputNames, [outputName] = session.outputNames;
  const run = async () => {
    const parts = [];
    for (let i = 0; i < n; i += batch) {
      const m = Math.min(batch, n - i);
      const feed = { [inputName]: new ort.Tensor('float32', x.slice(i * per, (i + m) * per), [m, ...dims]) };
      parts.push((await session.run(feed))[outputName].data);
    }
    return parts;
  };
  let parts = await run();
  if (repeatArg) {
    const repeat = parseInt(repeatArg, 10);
    const t0 = process.hrtime.bigint();
    for (let r = 0; r < repeat; ++r) parts = await run();
    const s = Number(process.hrtime.bigint() - t0) / 1e9;
    console.log((n * repeat / s).toFixed(1));
  }
  const k = parts[0].length / Math.min(batch, n);
  const out = new Float32Array(n * k);
  let o = 0;
  for (const p of parts) { out.set(p, o); o += p.length; }
  fs.writeFileSync(output, Buffer.from(out.buffer));
}

main().catch((e) => { console.error(`onnxruntime_predict: ${e.message}`); process.exit(1); });
