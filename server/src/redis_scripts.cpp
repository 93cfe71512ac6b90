#include "redis_scripts.h"

namespace volseg::server::redis_scripts {
namespace {

// Shared by every script. States are JobState's numbers (0 QUEUED, 1 RUNNING,
// 2 SUCCEEDED, 3 FAILED, 4 CANCELLED). Times are Redis' clock (TIME), in µs,
// so that every host agrees on them.
constexpr const char* kPrelude = R"lua(
local P = ARGV[1]
local function now_us()
  local t = redis.call('TIME')
  return tonumber(t[1]) * 1000000 + tonumber(t[2])
end
local function jk(id) return P .. 'job:' .. id end
-- Every change: version + 1 and an entry on the job's event stream (watchers wake on it).
local function bump(id, kind)
  local v = redis.call('HINCRBY', jk(id), 'version', 1)
  redis.call('XADD', P .. 'ev:' .. id, 'MAXLEN', '~', '256', '*', 'v', v, 'k', kind)
  return v
end
local function transition(id, state, msg, t)
  redis.call('HSET', jk(id), 'state', state)
  local v = bump(id, 's')
  redis.call('RPUSH', P .. 'tr:' .. id, state .. '|' .. t .. '|' .. v .. '|' .. msg)
end
local function del_blob(name, n)
  if not name or name == '' then return end
  for i = 0, tonumber(n or 0) - 1 do redis.call('DEL', P .. 'blob:' .. name .. ':' .. i) end
end
local function drop_message(m)
  if m and m ~= '' then
    redis.call('XACK', P .. 'queue', 'workers', m)
    redis.call('XDEL', P .. 'queue', m)
  end
end
local function bump_queued()
  for _, q in ipairs(redis.call('ZRANGE', P .. 'queued', 0, -1)) do bump(q, 'p') end
end
-- A final state: out of the queue and the running set, upload deleted, queue message acknowledged.
local function finish(id, state, ecode, emsg, msg, t)
  local j = jk(id)
  local h = redis.call('HMGET', j, 'iblob', 'ichunks', 'msg')
  redis.call('HSET', j, 'etime', t, 'ecode', ecode, 'emsg', emsg, 'owner', '', 'iblob', '', 'msg', '')
  redis.call('ZREM', P .. 'queued', id)
  redis.call('ZREM', P .. 'running', id)
  redis.call('ZADD', P .. 'done', math.floor(t / 1000), id)
  del_blob(h[1], h[2])
  drop_message(h[3])
  transition(id, state, msg, t)
end
local function snap(id)
  local h = redis.call('HGETALL', jk(id))
  if #h == 0 then return false end
  local rank = redis.call('ZRANK', P .. 'queued', id)
  return {h, redis.call('LRANGE', P .. 'tr:' .. id, 0, -1), rank or -1}
end
)lua";

RedisScript make(const char* body) { return RedisScript(std::string(kPrelude) + body); }

}  // namespace

// ARGV: P, id suffix, queue size, key, label, input name, options, part format,
// input bytes, input faces, upload blob, upload chunks.
// -> {'ok', id} | {'dup', id} | {'exists', id} | {'full', waiting}
const RedisScript& submit() {
  static const RedisScript s = make(R"lua(
local key = ARGV[4]
if key ~= '' then
  local e = redis.call('GET', P .. 'key:' .. key)
  if e and redis.call('EXISTS', jk(e)) == 1 then
    if redis.call('HGET', jk(e), 'opts') ~= ARGV[7] then return {'exists', e} end
    return {'dup', e}
  end
end
local n = redis.call('ZCARD', P .. 'queued')
if n >= tonumber(ARGV[3]) then return {'full', tostring(n)} end
local seq = redis.call('INCR', P .. 'seq')
local id = string.format('j-%06d-%s', seq, ARGV[2])
local t = now_us()
redis.call('HSET', jk(id), 'id', id, 'seq', seq, 'key', key, 'label', ARGV[5], 'iname', ARGV[6],
  'opts', ARGV[7], 'pfmt', ARGV[8], 'ibytes', ARGV[9], 'ifaces', ARGV[10], 'iblob', ARGV[11],
  'ichunks', ARGV[12], 'ctime', t, 'stime', 0, 'etime', 0, 'stage', 'queued', 'progress', 0,
  'cancel', 0, 'creason', '', 'ecode', '', 'emsg', '', 'owner', '', 'attempts', 0, 'version', 0,
  'rblob', '', 'rchunks', 0, 'rbytes', 0, 'msg', '')
for i = 0, tonumber(ARGV[12]) - 1 do redis.call('PERSIST', P .. 'blob:' .. ARGV[11] .. ':' .. i) end
redis.call('ZADD', P .. 'jobs', seq, id)
redis.call('ZADD', P .. 'queued', seq, id)
if key ~= '' then redis.call('SET', P .. 'key:' .. key, id) end
transition(id, 0, 'queued at position ' .. n, t)
redis.call('HSET', jk(id), 'msg', redis.call('XADD', P .. 'queue', '*', 'id', id))
return {'ok', id}
)lua");
  return s;
}

// ARGV: P, id -> {1, hash, transitions, rank} | {2, why evicted} | {0}
const RedisScript& get() {
  static const RedisScript s = make(R"lua(
local id = ARGV[2]
local r = snap(id)
if r then return {1, r[1], r[2], r[3]} end
local why = redis.call('GET', P .. 'tomb:' .. id)
if why then return {2, why} end
return {0}
)lua");
  return s;
}

// ARGV: P, after seq, page size, state mask (bit s: state s wanted)
// -> {next seq or 0, {hash, transitions, rank}...}
const RedisScript& list() {
  static const RedisScript s = make(R"lua(
local after, size, mask = tonumber(ARGV[2]), tonumber(ARGV[3]), tonumber(ARGV[4])
local out, last = {}, 0
while true do
  local ids = redis.call('ZRANGEBYSCORE', P .. 'jobs', '(' .. after, '+inf', 'WITHSCORES', 'LIMIT', 0, 200)
  if #ids == 0 then return {0, out} end
  for i = 1, #ids, 2 do
    after = tonumber(ids[i + 1])
    local st = tonumber(redis.call('HGET', jk(ids[i]), 'state') or '-1')
    if st >= 0 and math.floor(mask / 2 ^ st) % 2 == 1 then
      if #out == size then return {last, out} end
      out[#out + 1] = snap(ids[i])
      last = after
    end
  end
end
)lua");
  return s;
}

// ARGV: P, id, the CANCELLED error code -> 0 (no such job) | 1
const RedisScript& cancel() {
  static const RedisScript s = make(R"lua(
local id = ARGV[2]
local j = jk(id)
local h = redis.call('HMGET', j, 'state', 'cancel')
if not h[1] then return 0 end
if h[1] == '0' then
  redis.call('HSET', j, 'cancel', 1)
  finish(id, 4, ARGV[3], 'cancelled by CancelJob while queued', 'cancelled while queued', now_us())
elseif h[1] == '1' and h[2] == '0' then
  redis.call('HSET', j, 'cancel', 1, 'creason', 'cancelled by CancelJob while running')
  bump(id, 'p')
end
return 1
)lua");
  return s;
}

// ARGV: P, id, consumer, message id. A job that is final, gone, or owned under
// another message: the message is dropped and the answer is false. Otherwise
// the job is RUNNING on this consumer -> its spec fields.
const RedisScript& start() {
  static const RedisScript s = make(R"lua(
local id, me, m = ARGV[2], ARGV[3], ARGV[4]
local j = jk(id)
local h = redis.call('HMGET', j, 'state', 'msg', 'owner')
if (h[1] ~= '0' and h[1] ~= '1') or (h[2] and h[2] ~= m) then
  drop_message(m)
  return false
end
local t = now_us()
redis.call('HSET', j, 'owner', me, 'stime', t, 'stage', 'starting', 'progress', 0)
redis.call('HINCRBY', j, 'attempts', 1)
redis.call('ZREM', P .. 'queued', id)
redis.call('ZADD', P .. 'running', math.floor(t / 1000), id)
if h[1] == '0' then
  transition(id, 1, 'started on ' .. me, t)
else
  transition(id, 1, 'restarted on ' .. me .. ': ' .. (h[3] or '?') .. ' stopped heartbeating', t)
end
bump_queued()
return redis.call('HMGET', j, 'key', 'label', 'iname', 'opts', 'pfmt', 'ibytes', 'ifaces', 'iblob', 'ichunks', 'cancel')
)lua");
  return s;
}

// ARGV: P, consumer, renew (1: reset the claims' idle time, a write; 0: only
// read), then id, message id pairs -> per job: its cancel flag (0/1), or -1
// when this consumer no longer owns it.
const RedisScript& heartbeat() {
  static const RedisScript s = make(R"lua(
local me, out = ARGV[2], {}
for i = 4, #ARGV, 2 do
  local h = redis.call('HMGET', jk(ARGV[i]), 'owner', 'state', 'cancel', 'msg')
  if h[1] == me and h[2] == '1' and h[4] == ARGV[i + 1] then
    if ARGV[3] == '1' then redis.call('XCLAIM', P .. 'queue', 'workers', me, 0, ARGV[i + 1], 'JUSTID') end
    out[#out + 1] = tonumber(h[3])
  else
    out[#out + 1] = -1
  end
end
return out
)lua");
  return s;
}

// ARGV: P, consumer, id, stage, fraction -> 1 | 0 (not ours)
const RedisScript& progress() {
  static const RedisScript s = make(R"lua(
local j = jk(ARGV[3])
local h = redis.call('HMGET', j, 'owner', 'state')
if h[1] ~= ARGV[2] or h[2] ~= '1' then return 0 end
redis.call('HSET', j, 'stage', ARGV[4], 'progress', ARGV[5])
bump(ARGV[3], 'p')
return 1
)lua");
  return s;
}

// ARGV: P, consumer, id, state, error code, error message, transition message,
// result blob, result chunks, result bytes -> 1 | 0 (not ours: another worker
// took the job over, its result counts; the caller deletes this blob).
const RedisScript& finish() {
  static const RedisScript s = make(R"lua(
local id = ARGV[3]
local j = jk(id)
local h = redis.call('HMGET', j, 'owner', 'state', 'creason')
if h[1] ~= ARGV[2] or h[2] ~= '1' then return 0 end
local state, emsg, msg = tonumber(ARGV[4]), ARGV[6], ARGV[7]
if state == 4 and h[3] and h[3] ~= '' then emsg = h[3]; msg = h[3] end
if state == 2 then redis.call('HSET', j, 'stage', 'done', 'progress', 1) end
redis.call('HSET', j, 'rblob', ARGV[8], 'rchunks', ARGV[9], 'rbytes', ARGV[10])
redis.call('INCRBY', P .. 'bytes', ARGV[10])
finish(id, state, ARGV[5], emsg, msg, now_us())
return 1
)lua");
  return s;
}

// ARGV: P, consumer, id, reason, the CANCELLED error code -> 1 (QUEUED again) |
// 2 (its cancel was requested: CANCELLED instead) | 0 (not ours)
const RedisScript& release() {
  static const RedisScript s = make(R"lua(
local id = ARGV[3]
local j = jk(id)
local h = redis.call('HMGET', j, 'owner', 'state', 'seq', 'msg', 'cancel', 'creason')
if h[1] ~= ARGV[2] or h[2] ~= '1' then return 0 end
local t = now_us()
if h[5] == '1' then
  finish(id, 4, ARGV[5], h[6], h[6], t)
  return 2
end
drop_message(h[4])
redis.call('ZREM', P .. 'running', id)
redis.call('ZADD', P .. 'queued', h[3], id)
redis.call('HSET', j, 'owner', '', 'stage', 'queued', 'progress', 0)
transition(id, 0, ARGV[4], t)
redis.call('HSET', j, 'msg', redis.call('XADD', P .. 'queue', '*', 'id', id))
return 1
)lua");
  return s;
}

// ARGV: P, retention ms, budget bytes, tombstone TTL s, retention s (text),
// budget MiB (text) -> jobs evicted. The newest finished job always stays.
const RedisScript& evict() {
  static const RedisScript s = make(R"lua(
local now_ms = math.floor(now_us() / 1000)
local function forget(id, why)
  local j = jk(id)
  local h = redis.call('HMGET', j, 'rblob', 'rchunks', 'rbytes', 'key', 'iblob', 'ichunks')
  del_blob(h[1], h[2])
  del_blob(h[5], h[6])
  redis.call('DECRBY', P .. 'bytes', tonumber(h[3] or 0))
  if h[4] and h[4] ~= '' and redis.call('GET', P .. 'key:' .. h[4]) == id then
    redis.call('DEL', P .. 'key:' .. h[4])
  end
  redis.call('DEL', j, P .. 'tr:' .. id, P .. 'ev:' .. id)
  redis.call('ZREM', P .. 'jobs', id)
  redis.call('ZREM', P .. 'done', id)
  redis.call('SET', P .. 'tomb:' .. id, why, 'EX', ARGV[4])
  redis.call('INCR', P .. 'evicted')
end
local n = 0
local old = redis.call('ZRANGEBYSCORE', P .. 'done', '-inf', '(' .. (now_ms - tonumber(ARGV[2])),
  'WITHSCORES', 'LIMIT', 0, 500)
for i = 1, #old, 2 do
  forget(old[i], 'finished ' .. math.floor((now_ms - tonumber(old[i + 1])) / 1000) .. ' s ago, kept for ' ..
    ARGV[5] .. ' s (--retention-s)')
  n = n + 1
end
while n < 1000 and tonumber(redis.call('GET', P .. 'bytes') or '0') > tonumber(ARGV[3]) and
    redis.call('ZCARD', P .. 'done') > 1 do
  forget(redis.call('ZRANGE', P .. 'done', 0, 0)[1], 'results over the retention budget of ' .. ARGV[6] ..
    ' MiB (--retention-mb); oldest finished jobs are evicted first')
  n = n + 1
end
return n
)lua");
  return s;
}

// ARGV: P, idle ms, this process' consumer name ("" for none) -> consumers
// removed. A consumer name stays in the group after its process is gone (every
// worker process has its own, HOST-PID-RANDOM), so the group would grow with
// every restart. Only a consumer with no pending message is removed: nothing
// it holds can be lost, and a live one that is removed anyway (idle between
// jobs for longer than asked) is made again by its next XREADGROUP.
const RedisScript& reap_consumers() {
  static const RedisScript s = make(R"lua(
local q, idle_ms, me = P .. 'queue', tonumber(ARGV[2]), ARGV[3]
local cs = redis.pcall('XINFO', 'CONSUMERS', q, 'workers')
if type(cs) ~= 'table' or cs.err then return 0 end
local n = 0
for _, c in ipairs(cs) do
  local f = {}
  for i = 1, #c, 2 do f[c[i]] = c[i + 1] end
  if tonumber(f['pending']) == 0 and (f['name'] == me or tonumber(f['idle']) >= idle_ms) then
    redis.call('XGROUP', 'DELCONSUMER', q, 'workers', f['name'])
    n = n + 1
  end
end
return n
)lua");
  return s;
}

}  // namespace volseg::server::redis_scripts
