// Opens a page in headless Chromium over the DevTools protocol (a pipe: no
// port, no npm package) and reports, as one JSON line on stdout: the page's
// #state once it is written (fxr view's page writes it when frame N shows),
// the wall time from navigation to then, every console error and uncaught
// exception, and a screenshot (PNG) when asked.
// Usage: node scripts/page_check.js URL [SCREENSHOT.png] [TIMEOUT_S]
'use strict';
const { spawn } = require('child_process');
const fs = require('fs');
const os = require('os');
const path = require('path');

const [url, shot, timeoutS = '60'] = process.argv.slice(2);
if (!url) { console.error('usage: page_check.js URL [SCREENSHOT.png] [TIMEOUT_S]'); process.exit(2); }
const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'fxr-chromium-'));
const chrome = spawn('chromium', ['--headless=new', '--no-sandbox', '--enable-unsafe-swiftshader', '--use-angle=swiftshader',
  '--window-size=1200,900', '--remote-debugging-pipe', `--user-data-dir=${profile}`, 'about:blank'],
  { stdio: ['ignore', 'ignore', 'ignore', 'pipe', 'pipe'] });
const send = chrome.stdio[3], recv = chrome.stdio[4];
for (const s of [send, recv]) s.on('error', () => {});  // the pipe closes when chromium is killed
let id = 0, buffer = '';
const waiting = new Map(), errors = [];
function call(method, params = {}, sessionId) {
  return new Promise((resolve, reject) => {
    waiting.set(++id, { resolve, reject });
    send.write(JSON.stringify({ id, method, params, sessionId }) + '\0');
  });
}
recv.on('data', (chunk) => {
  buffer += chunk.toString();
  let end;
  while ((end = buffer.indexOf('\0')) >= 0) {
    const m = JSON.parse(buffer.slice(0, end));
    buffer = buffer.slice(end + 1);
    if (m.id && waiting.has(m.id)) {
      const w = waiting.get(m.id);
      waiting.delete(m.id);
      m.error ? w.reject(new Error(m.error.message)) : w.resolve(m.result);
    } else if (m.method === 'Runtime.exceptionThrown') {
      errors.push(m.params.exceptionDetails.exception?.description || m.params.exceptionDetails.text);
    } else if (m.method === 'Runtime.consoleAPICalled' && m.params.type === 'error') {
      errors.push(m.params.args.map((a) => a.value ?? a.description).join(' '));
    } else if (m.method === 'Log.entryAdded' && m.params.entry.level === 'error') {
      errors.push(m.params.entry.text);
    }
  }
});
let finished = false;
function finish(code, out) {
  if (finished) return;
  finished = true;
  process.stdout.write(JSON.stringify(out) + '\n');
  chrome.on('exit', () => {
    // Chromium's helper processes may still be writing the profile when the
    // browser itself has exited (seen under load: ENOTEMPTY): retry, and a
    // profile left in /tmp never fails the page's check.
    try {
      fs.rmSync(profile, { recursive: true, force: true, maxRetries: 10, retryDelay: 100 });
    } catch (e) {
      process.stderr.write(`page_check: left ${profile}: ${e.code || e.message}\n`);
    }
    process.exit(code);
  });
  chrome.kill();
}
setTimeout(() => finish(1, { error: `no #state within ${timeoutS} s`, errors }), 1000 * Number(timeoutS));
(async () => {
  const { targetId } = await call('Target.createTarget', { url: 'about:blank' });
  const { sessionId } = await call('Target.attachToTarget', { targetId, flatten: true });
  for (const domain of ['Runtime', 'Log', 'Page']) await call(`${domain}.enable`, {}, sessionId);
  const t0 = Date.now();
  await call('Page.navigate', { url }, sessionId);
  for (;;) {
    const r = await call('Runtime.evaluate', { expression: "document.getElementById('state')?.textContent || ''",
                                               returnByValue: true }, sessionId);
    if (r.result.value) {
      const wall = Date.now() - t0;
      if (shot) {
        const png = await call('Page.captureScreenshot', { format: 'png' }, sessionId);
        fs.writeFileSync(shot, Buffer.from(png.data, 'base64'));
      }
      finish(0, { state: JSON.parse(r.result.value), wall_ms: wall, errors });
    }
    await new Promise((r2) => setTimeout(r2, 20));
  }
})().catch((e) => finish(1, { error: String(e), errors }));
