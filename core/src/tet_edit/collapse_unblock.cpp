// A collapse refused only because it would turn over (or flatten) a few
// tets is made after flips remove them (tet_edit/collapse.h,
// CollapseOptions::flips). What the collapse step leaves below 1 µm are
// mostly interface edges inside the solid whose merged star has an empty
// kernel (docs/method.md, "Tried, not kept: a relocating collapse"): no
// position of the vertex keeps its tets positive, but other tets at it do.
// Each flip is kept only when it leaves fewer such blockers, and everything
// is undone unless the collapse is made at the end under all its rules.
// Part of the Collapser (tet_edit/collapser.h).
#include <algorithm>

#include "tet_edit/collapser.h"

namespace volseg::tet_edit::detail {

namespace {

// More blockers than this are not tried: each costs a few flips.
constexpr size_t kMaxBlockers = 4;
constexpr int kMaxFlips = 8;  // flips kept for one collapse

}  // namespace

// The tets at a (without b) that the collapse of a onto b would turn over or flatten.
std::vector<uint32_t> Collapser::blockers(uint32_t a, uint32_t b) const {
  std::vector<uint32_t> out;
  for (uint32_t t : star_[a])
    if (!has(m_.tets[t], b) && !moved_ok(t, a, b)) out.push_back(t);
  return out;
}

// Fewer than `count` tets block.
bool Collapser::fewer_blockers(uint32_t a, uint32_t b, size_t count) const {
  size_t n = 0;
  for (uint32_t t : star_[a])
    if (!has(m_.tets[t], b) && !moved_ok(t, a, b) && ++n >= count) return false;
  return true;
}

// The latest change at a vertex of a tet at a.
uint64_t Collapser::last_change_at(uint32_t a) const {
  uint64_t last = 0;
  for (uint32_t t : star_[a])
    for (uint32_t w : m_.tets[t]) last = std::max(last, stamp_[w]);
  return last;
}

// The first flip at a blocker (a, p, q, r) that leaves fewer than `count`
// blockers: the 2-3 flip of its face pqr, the removal of pq, qr or rp, of
// ap, aq or ar. Each is undone unless it does. Blockers share edges (ap
// often, pq sometimes): an edge whose removal was tried for one is not tried
// again for the next, on the same mesh (an undone flip leaves every tet and
// list as it was) and with the same count, so with the same outcome. That
// skipped a third of the edge removals on scaling-elephant-1200k.
bool Collapser::flip_a_blocker(uint32_t a, uint32_t b, size_t count) {
  auto fewer = [&](auto flip) {
    Journal j = save({});
    open_.push_back(&j);
    const bool made = flip() && fewer_blockers(a, b, count);
    open_.pop_back();
    if (!made) restore(j);
    return made;
  };
  std::vector<std::array<uint32_t, 2>> tried;
  auto removed = [&](uint32_t p, uint32_t q) {
    const std::array<uint32_t, 2> e = edge_key(p, q);
    if (std::find(tried.begin(), tried.end(), e) != tried.end()) return false;
    tried.push_back(e);
    return fewer([&] { return remove_edge(p, q); });
  };
  for (uint32_t t : blockers(a, b)) {
    std::array<uint32_t, 3> o{};
    int n = 0;
    for (uint32_t w : m_.tets[t])
      if (w != a) o[n++] = w;
    if (fewer([&] { return flip_23(t, a); })) return true;
    for (int k = 0; k < 3; ++k)
      if (removed(o[k], o[(k + 1) % 3])) return true;
    for (int k = 0; k < 3; ++k)
      if (removed(a, o[k])) return true;
  }
  return false;
}

// Flips until no tet blocks the collapse of a onto b, then the collapse
// under every rule (try_collapse); all undone unless it is made.
bool Collapser::try_unblocked(uint32_t a, uint32_t b) {
  if (!outer_stays(a, b)) return false;  // flips move no outer face
  // Tried, and nothing changed at a since: it would fail again (read first,
  // as it needs no blocker count: the count is the one it failed with).
  const uint64_t key = uint64_t{a} << 32 | b;
  if (auto it = unblock_failed_.find(key); it != unblock_failed_.end() && last_change_at(a) <= it->second)
    return false;
  size_t count = blockers(a, b).size();
  if (count == 0 || count > kMaxBlockers) return false;
  Journal j = save({});
  open_.push_back(&j);
  ++defer_;
  int flips = 0;
  while (count > 0 && flips < kMaxFlips && flip_a_blocker(a, b, count)) ++flips, count = blockers(a, b).size();
  bool made = false;
  if (count == 0) {
    capture({a, b});
    made = try_collapse(a, b);
  }
  open_.pop_back();
  --defer_;
  if (!made) {
    restore(j);
    unblock_failed_[key] = changes_;
    return false;
  }
  result.flips += static_cast<size_t>(flips);
  ++result.unblocked;
  commit();
  return true;
}

// A collapse of a onto b as it is, else after flips (when on).
bool Collapser::collapse_edge(uint32_t a, uint32_t b) {
  return try_collapse(a, b) || (o_.flips && try_unblocked(a, b));
}

}  // namespace volseg::tet_edit::detail
