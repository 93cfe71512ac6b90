// GET /v1/jobs/{id}/events: server-sent events (WHATWG HTML), one per state
// change and progress step, from the job API's WatchCursor as WatchJob sends them.
#include "http_request.h"
#include "http_service_impl.h"

namespace volseg::server {

void HttpService::Impl::events(const httplib::Request& req, httplib::Response& res, const std::string& id) {
  auto snap = deps.api.get(id);
  if (!snap) return problem(req, res, snap.error());
  // Last-Event-ID: the job version of the last event a client saw (event ids
  // are versions, the same on every front end of a shared store); nullopt
  // when absent or not one of ours.
  const std::optional<uint64_t> last = parse_decimal(req.get_header_value("Last-Event-ID"));
  // An EventSource reconnects after the stream ends, sending the last id it
  // saw; when that was the finished job's final event there is nothing more:
  // 204 tells it to stop. A first request (no Last-Event-ID) still gets the
  // final event, and so does a client that lost its stream before the end (on any front end).
  if (req.has_header("Last-Event-ID") && is_final(snap->state) &&
      (!last || snap->transitions.empty() || *last >= snap->transitions.back().version)) {
    res.status = 204;
    return;
  }
  const uint32_t max_streams = std::max(1u, config.threads > 2 ? config.threads - 2 : 1u);
  if (self.streams_.fetch_add(1) + 1 > max_streams) {
    self.streams_--;
    return problem(req, res, service_error(ServiceCode::kStreamLimit,
                                           std::to_string(max_streams) +
                                               " event streams are open, the limit (--http-threads minus 2); retry later"));
  }
  auto st = std::make_shared<SseStream>();
  st->id = id;
  st->cursor.emplace(*snap);  // the current state first, as WatchJob
  if (last) st->cursor->resume_after(*last, *snap);  // a reconnect: only what came after
  {
    std::lock_guard<std::mutex> lock(streams_mutex);
    st->stopping = stopping;
    std::erase_if(streams, [](const std::weak_ptr<SseStream>& w) { return w.expired(); });
    streams.push_back(st);
  }
  st->token = deps.api.subscribe(id, [w = std::weak_ptr<SseStream>(st)] {
    if (auto s = w.lock()) {
      {
        std::lock_guard<std::mutex> l(s->mutex);
        s->dirty = true;
      }
      s->cv.notify_all();
    }
  });
  res.set_header("Cache-Control", "no-cache");
  res.set_header("X-Accel-Buffering", "no");
  const auto heartbeat = std::chrono::duration<double>(config.sse_heartbeat_s);
  JobApi& api = deps.api;
  res.set_chunked_content_provider(
      "text/event-stream",
      [st, heartbeat, &api](size_t, httplib::DataSink& sink) {
        bool stopping = false;
        {
          std::unique_lock<std::mutex> lock(st->mutex);
          if (!st->cv.wait_for(lock, heartbeat, [&] { return st->dirty || st->stopping; }))
            return sink.write(": keep-alive\n\n", 14);  // false once the client is gone: the stream ends
          st->dirty = false;
          stopping = st->stopping;
        }
        auto s = api.get(st->id);
        if (!s) {  // evicted meanwhile
          sink.done();
          return true;
        }
        // Every state change not yet sent, then the progress when it moved.
        while (auto ev = st->cursor->next(*s)) {
          v1::JobEvent e;
          to_event(*s, ev->transition, /*with_result=*/ev->transition != nullptr, &e);
          const std::string msg = "id: " + std::to_string(ev->id) + "\nevent: " +
                                  (ev->transition ? "state" : "progress") + "\ndata: " + to_json(e) + "\n\n";
          if (!sink.write(msg.data(), msg.size())) return false;
          if (st->cursor->final_sent()) break;
        }
        if (st->cursor->final_sent() || stopping) sink.done();
        return true;
      },
      [this, st](bool) {
        deps.api.unsubscribe(st->token);
        self.streams_--;
      });
}

void HttpService::Impl::end_streams() {
  std::vector<std::shared_ptr<SseStream>> open;
  {
    std::lock_guard<std::mutex> lock(streams_mutex);
    stopping = true;
    for (auto& w : streams)
      if (auto s = w.lock()) open.push_back(std::move(s));
    streams.clear();
  }
  for (auto& s : open) {
    {
      std::lock_guard<std::mutex> l(s->mutex);
      s->stopping = true;
      s->dirty = true;
    }
    s->cv.notify_all();
  }
}

}  // namespace volseg::server
