// The Lua scripts that make each change of a job in Redis atomic (one script
// = one transaction, whichever process runs it). ARGV[1] is always the key
// prefix; the keys (see redis_job_store.h, "Layout") are built from it, so the
// store needs one Redis instance, not a cluster.
#pragma once

#include "redis_client.h"

namespace volseg::server::redis_scripts {

const RedisScript& submit();     // new QUEUED job, or the retained one with the key
const RedisScript& get();        // hash + transitions + queue rank, or the tombstone
const RedisScript& list();       // a page in creation order, filtered by state
const RedisScript& cancel();     // QUEUED: CANCELLED; RUNNING: cancel flag
const RedisScript& start();      // a delivered queue message: the job RUNNING here
const RedisScript& heartbeat();  // keep claims alive, read cancel flags
const RedisScript& progress();   // stage + fraction, only by the job's owner
const RedisScript& finish();     // final state, only by the job's owner
const RedisScript& release();    // hand a running job back to the queue
const RedisScript& evict();      // retention: old or over-budget jobs become tombstones
const RedisScript& reap_consumers();  // worker names that hold nothing and are gone (or are us, leaving)

}  // namespace volseg::server::redis_scripts
