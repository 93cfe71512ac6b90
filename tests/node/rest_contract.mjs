// Real answers of a running volseg-server against docs/openapi.yaml, and its
// event stream through a WHATWG EventSource (tests/rest_contract_test.sh
// starts the server and Prism's validating proxy).
//   node rest_contract.mjs SERVER_URL PRISM_URL TOKEN MESH_FILE
// Every request goes through the proxy; a response Prism finds in breach of the
// document (header sl-violations, location "response") fails the test.
import { readFileSync } from 'node:fs';
import { EventSource } from 'eventsource';

const [server, prism, token, meshFile] = process.argv.slice(2);
const auth = { Authorization: `Bearer ${token}` };
const mesh = readFileSync(meshFile);
let passed = 0, failed = 0;

function check(ok, what) {
  if (ok) passed++;
  else {
    failed++;
    console.error(`FAIL: ${what}`);
  }
}

// One request through the proxy: status as expected, no response violation.
async function call(method, path, { status, headers = {}, body, withAuth = true } = {}) {
  const res = await fetch(prism + path, { method, headers: { ...(withAuth ? auth : {}), ...headers }, body });
  const bytes = Buffer.from(await res.arrayBuffer());
  const violations = JSON.parse(res.headers.get('sl-violations') || '[]');
  const response = violations.filter((v) => v.location && v.location[0] === 'response');
  check(res.status === status, `${method} ${path}: status ${res.status}, expected ${status}: ${bytes.toString().slice(0, 300)}`);
  check(response.length === 0, `${method} ${path} ${res.status}: the answer breaks docs/openapi.yaml: ${JSON.stringify(response)}`);
  const type = res.headers.get('content-type') || '';
  return { res, bytes, json: type.includes('json') ? JSON.parse(bytes.toString() || 'null') : null };
}

async function untilState(id, states) {
  for (let i = 0; i < 600; i++) {
    const r = await fetch(`${server}/v1/jobs/${id}`, { headers: auth });
    const j = await r.json();
    if (states.includes(j.state)) return j;
    await new Promise((ok) => setTimeout(ok, 100));
  }
  throw new Error(`job ${id} never reached ${states}`);
}

async function contract() {
  await call('GET', '/healthz', { status: 200, withAuth: false });
  await call('GET', '/readyz', { status: 200, withAuth: false });
  await call('GET', '/metrics', { status: 200, withAuth: false });
  const submitted = await call('POST', '/v1/jobs?discretize.target_tets=3000&client_label=contract', {
    status: 202, headers: { 'Content-Type': 'model/obj', 'Idempotency-Key': 'contract-1' }, body: mesh,
  });
  const id = submitted.json.id;
  await call('POST', '/v1/jobs?discretize.target_tets=3000&client_label=contract', {
    status: 200, headers: { 'Content-Type': 'model/obj', 'Idempotency-Key': 'contract-1' }, body: mesh,
  });
  await call('GET', '/v1/jobs', { status: 200 });
  await call('GET', '/v1/jobs?state=RUNNING&page_size=10', { status: 200 });
  await call('GET', '/v1/jobs?page_token=bogus', { status: 400 });
  await untilState(id, ['SUCCEEDED']);
  const job = await call('GET', `/v1/jobs/${id}`, { status: 200 });
  check(job.json.result && job.json.result.parts.length >= 2, 'a SUCCEEDED job has its parts');
  await call('GET', `/v1/jobs/${id}/report`, { status: 200 });
  await call('GET', `/v1/jobs/${id}/parts/0`, { status: 200 });
  await call('GET', `/v1/jobs/${id}/parts/1?format=stl`, { status: 206, headers: { Range: 'bytes=0-99' } });
  await call('GET', `/v1/jobs/${id}/parts/0?format=3mf`, { status: 200 });
  await call('GET', `/v1/jobs/${id}/parts/0`, { status: 416, headers: { Range: 'bytes=999999999-' } });
  await call('GET', `/v1/jobs/${id}/parts/99`, { status: 404 });
  await call('GET', `/v1/jobs/${id}/parts/0?format=obj`, { status: 400 });
  const stream = await call('GET', `/v1/jobs/${id}/events`, { status: 200 });
  // Reconnecting with the id of the final event it saw (event ids are job versions): 204.
  const ids = [...stream.bytes.toString().matchAll(/^id: (\d+)$/gm)].map((m) => m[1]);
  check(ids.length === 1, `a finished job's stream has its final event only: ids ${ids}`);
  await call('GET', `/v1/jobs/${id}/events`, { status: 204, headers: { 'Last-Event-ID': ids[ids.length - 1] || '0' } });
  await call('POST', `/v1/jobs/${id}:cancel`, { status: 200 });  // no body
  await call('GET', '/v1/jobs/j-nope', { status: 404 });
  await call('GET', '/v1/jobs/j-nope/report', { status: 404 });
  await call('POST', '/v1/jobs/j-nope:cancel', { status: 404 });
  await call('POST', '/v1/jobs', { status: 415, headers: { 'Content-Type': 'text/plain' }, body: 'v 0 0 0\n' });
  await call('POST', '/v1/jobs?input_format=stl', { status: 400, headers: { 'Content-Type': 'application/octet-stream' }, body: 'solid x\nendsolid x\n' });
  await call('POST', '/v1/jobs?seed=abc', { status: 400, headers: { 'Content-Type': 'model/obj' }, body: mesh });
  await call('POST', '/v1/jobs?discretize.target_tets=999999999', { status: 400, headers: { 'Content-Type': 'model/obj' }, body: mesh });
  // (413 is answered before the body is read and the connection then closes:
  // Prism's upstream client reports that as EPIPE, so it is tested with raw
  // sockets and curl-like clients in http_service_test instead.)
  await call('GET', '/v1/jobs', { status: 401, withAuth: false });
  // A job cancelled while it waits: its report is 409.
  const slow = await call('POST', '/v1/jobs?discretize.target_tets=200000', { status: 202, headers: { 'Content-Type': 'model/obj' }, body: mesh });
  const queued = await call('POST', '/v1/jobs?discretize.target_tets=3000', { status: 202, headers: { 'Content-Type': 'model/obj' }, body: mesh });
  await call('GET', `/v1/jobs/${queued.json.id}/report`, { status: 409 });
  await call('POST', `/v1/jobs/${queued.json.id}:cancel`, { status: 200 });
  await call('POST', `/v1/jobs/${slow.json.id}:cancel`, { status: 200 });
  await untilState(slow.json.id, ['CANCELLED', 'SUCCEEDED']);
  await call('GET', `/v1/jobs/${queued.json.id}`, { status: 200 });
}

// EventSource on a job from QUEUED to SUCCEEDED: it gets the state events,
// and after the stream ends its reconnection (with Last-Event-ID) gets 204 and
// it stops: CLOSED, not reconnecting every few seconds for ever.
async function eventSource() {
  const r = await fetch(`${server}/v1/jobs?discretize.target_tets=3000`, {
    method: 'POST', headers: { ...auth, 'Content-Type': 'model/obj' }, body: mesh,
  });
  const { id } = await r.json();
  const states = [];
  let opens = 0;
  const es = new EventSource(`${server}/v1/jobs/${id}/events`, {
    fetch: (input, init) => fetch(input, { ...init, headers: { ...init.headers, ...auth } }),
  });
  es.addEventListener('open', () => opens++);
  es.addEventListener('state', (e) => states.push(JSON.parse(e.data).state));
  const closed = await new Promise((resolve) => {
    const timer = setTimeout(() => resolve(false), 60000);
    es.addEventListener('error', () => {
      if (es.readyState === EventSource.CLOSED) {
        clearTimeout(timer);
        resolve(true);
      }
    });
  });
  es.close();
  check(closed, `EventSource stopped after the final state (readyState ${es.readyState}, opens ${opens})`);
  check(states.at(-1) === 'SUCCEEDED', `EventSource got the final state: ${states}`);
  check(opens === 1, `one stream was opened, the reconnection got 204: opens ${opens}`);
}

try {
  await contract();
  await eventSource();
} catch (e) {
  failed++;
  console.error(`FAIL: ${e.stack || e}`);
}
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
