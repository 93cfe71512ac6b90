// The collapse step's undo (tet_edit/collapser.h): an edit that may be
// undone (a small-angle edit kept only when it improves, a collapse after
// flips kept only when the collapse is made) saves what it may overwrite
// first; a collapse after flips queues the short edges it makes only once
// it is kept.
#include <algorithm>

#include "tet_edit/collapser.h"

namespace volseg::tet_edit::detail {

Collapser::Journal Collapser::save(const std::vector<uint32_t>& verts) const {
  Journal j;
  j.positions = m_.positions.size(), j.tets = m_.tets.size(), j.labels = m_.tet_labels.size();
  j.outer = outer_.size();
  j.pending = pending_.size();
  j.result = result;
  extend(j, verts);
  return j;
}

// Adds to j the tets and outer faces at verts and the lists of every vertex
// of those tets, as they are now. restore() writes entries back last first,
// so what a journal saw first of each is what stays.
void Collapser::extend(Journal& j, const std::vector<uint32_t>& verts) const {
  std::vector<uint32_t> touched;  // every vertex of a tet at verts: their lists change
  for (uint32_t v : verts) {
    for (uint32_t t : star_[v]) {
      j.tet.emplace_back(t, m_.tets[t]);
      j.dead.emplace_back(t, dead_[t]);
      touched.insert(touched.end(), m_.tets[t].begin(), m_.tets[t].end());
    }
    for (uint32_t f : outers_[v]) j.outer_face.emplace_back(f, outer_[f]);
  }
  std::sort(touched.begin(), touched.end());
  touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
  for (uint32_t w : touched) j.star.emplace_back(w, star_[w]), j.outers.emplace_back(w, outers_[w]);
}

// Every open journal (an edit inside an edit: flips inside a small-angle
// edit) sees what an edit at verts is about to change.
void Collapser::capture(const std::vector<uint32_t>& verts) {
  for (Journal* j : open_) extend(*j, verts);
}

// What a flip changes, for every open journal: the tet lists at its
// vertices and whether its old tets are alive (it writes no tet, and
// appends the new ones).
void Collapser::capture_flip(const std::vector<uint32_t>& verts, const std::vector<uint32_t>& old) {
  for (Journal* j : open_) {
    for (uint32_t v : verts) j->star.emplace_back(v, star_[v]);
    for (uint32_t t : old) j->dead.emplace_back(t, dead_[t]);
  }
}

void Collapser::restore(Journal& j) {
  auto back = [](auto& entries, auto write) {
    for (auto it = entries.rbegin(); it != entries.rend(); ++it) write(*it);
  };
  back(j.tet, [&](auto& e) { m_.tets[e.first] = e.second; });
  back(j.dead, [&](auto& e) { dead_[e.first] = e.second; });
  back(j.outer_face, [&](auto& e) { outer_[e.first] = e.second; });
  back(j.star, [&](auto& e) { star_[e.first] = e.second; });
  back(j.outers, [&](auto& e) { outers_[e.first] = e.second; });
  m_.positions.resize(j.positions), star_.resize(j.positions), outers_.resize(j.positions);
  edited_.resize(j.positions), stamp_.resize(j.positions), input_corner_.resize(j.positions);
  m_.tets.resize(j.tets), region_.resize(j.tets), dead_.resize(j.tets);
  m_.tet_labels.resize(j.labels);
  outer_.resize(j.outer);
  pending_.resize(std::min(pending_.size(), j.pending));
  result = j.result;
}

// A tet at v changed: its short edges are queued, and its corners marked for
// the small-angle rounds. Inside a collapse after flips (defer_) the queueing
// waits for commit(): an undone attempt's entries would be tried again, and
// the attempt with them, for ever. (A small-angle edit queues at once, and
// its entries stay when it is undone: they name the short edges around it,
// worth a retry once the round has changed the mesh; the queue checks that
// an entry's edge is short now, as a split can reuse a vertex id.)
void Collapser::changed_at(uint32_t v) {
  ++changes_;
  for (uint32_t t : star_[v])
    for (uint32_t w : m_.tets[t]) edited_[w] = edit_round_, stamp_[w] = changes_;
  if (defer_ == 0)
    for (uint32_t t : star_[v]) push_short_edges_of(t);
  else
    pending_.push_back(v);
}

// The outermost deferring edit is kept: the short edges at the vertices it
// changed are queued.
void Collapser::commit() {
  if (defer_ > 0) return;
  for (uint32_t v : pending_)
    if (v < star_.size())
      for (uint32_t t : star_[v]) push_short_edges_of(t);
  pending_.clear();
}

}  // namespace volseg::tet_edit::detail
