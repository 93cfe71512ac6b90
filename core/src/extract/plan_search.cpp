// Stage 4's entry (§3.4): the greedy run of the loop (extract/extract_loop.cpp),
// and when its plan fails, a bounded search: the loop runs again from the same
// input, first with the trim on (when it was off), then taking at one split a
// runner-up of the planes split.cpp ranks, and the first plan that verifies
// is kept (method-extraction.md, "Searching over the split planes").
#include "extract/internal.h"

#include <chrono>
#include <deque>
#include <optional>

#include <tbb/parallel_invoke.h>
#include <tbb/task_group.h>

namespace volseg::extract {
namespace {

// Runner-up planes tried at one split: the second and the third best.
constexpr int kRunnerUps = 2;

Status check_inputs(const TetMesh& tets, const std::vector<uint32_t>& tet_region,
                    const std::vector<uint32_t>& region_label, const PartSet& set) {
  if (set.positions.size() != tets.positions.size()) {
    return make_error(ErrorCode::kInvalidOption,
                      "part set has " + std::to_string(set.positions.size()) +
                          " positions, tet mesh " + std::to_string(tets.positions.size()));
  }
  if (tet_region.size() != tets.tets.size()) {
    return make_error(ErrorCode::kInvalidOption, "tet_region has " +
                                                     std::to_string(tet_region.size()) +
                                                     " entries for " +
                                                     std::to_string(tets.tets.size()) + " tets");
  }
  for (const Part& p : set.parts) {
    if (p.region >= region_label.size()) {
      return make_error(ErrorCode::kInvalidOption, "part " + std::to_string(p.index) +
                                                       " has region " + std::to_string(p.region) +
                                                       " without a label");
    }
  }
  return {};
}

// Stage 4's input, kept for the retries (each starts from it).
struct Meshes {
  TetMesh tets;
  std::vector<uint32_t> tet_region, region_label;
  PartSet set;
};

// Stage 4's input copied for the retries on another core while the greedy
// run's first search reads it (the greedy run waits for the copy before it
// changes the meshes: LoopChoices::before_change). Every way out of
// refine_extraction waits for it too.
class InputCopy {
 public:
  InputCopy(const TetMesh& tets, const std::vector<uint32_t>& tet_region,
            const std::vector<uint32_t>& region_label, const PartSet& set) {
    copying_.run([this, t = &tets, tr = &tet_region, rl = &region_label, s = &set] {
      tbb::parallel_invoke([&] { copy_meshes(*t, *tr, meshes_.tets, meshes_.tet_region); },
                           [&] { meshes_.region_label = *rl, meshes_.set = *s; });
    });
  }
  InputCopy(const InputCopy&) = delete;
  InputCopy& operator=(const InputCopy&) = delete;
  // A copy that failed (out of memory) throws from wait() or get(), as the
  // serial copy did; on a way out that no longer needs it, not from here.
  ~InputCopy() {
    try {
      copying_.wait();
    } catch (...) {
    }
  }
  void wait() { copying_.wait(); }
  const Meshes& get() {
    copying_.wait();
    return meshes_;
  }

 private:
  Meshes meshes_;
  tbb::task_group copying_;
};

// One retry: the planes passed over per split, and whether the trim is on.
struct Retry {
  std::vector<int> skip;
  bool trim = false;
};

// A retry for messages, e.g. "trim on, planes 0 2" (a runner-up at the second split).
std::string describe(const Retry& r) {
  std::string out = r.trim ? "trim on" : "trim off";
  if (!r.skip.empty()) out += ", planes";
  for (int s : r.skip) out += " " + std::to_string(s);
  return out;
}

// The retries after `base` made the splits `made`: at each split after
// base's last runner-up, each runner-up in turn. Breadth first over these,
// every retry differs from the greedy plan at as few splits as the budget
// allows, the earliest splits first.
void queue_children(const Retry& base, const std::vector<int>& made, std::deque<Retry>& queue) {
  for (size_t i = base.skip.size(); i < made.size(); ++i)
    for (int s = 1; s <= kRunnerUps; ++s) {
      Retry child = base;
      child.skip.resize(i, 0);
      child.skip.push_back(s);
      queue.push_back(std::move(child));
    }
}

// The search after a failed greedy plan: at most opt.split_retries runs,
// each abandoned at the first part it gives up on; the first that verifies
// replaces the meshes and the plan. Deterministic: the runs and their order
// depend on the plans only.
Status search_splits(const Meshes& input, TetMesh& tets, std::vector<uint32_t>& tet_region,
                     std::vector<uint32_t>& region_label, PartSet& set, ExtractionPlan& plan,
                     const ExtractOptions& opt, Context& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  std::deque<Retry> queue;
  // The trim (off by default: organic models pay for it) frees parts whose
  // interface bulges past their patch, which no plane choice does.
  if (opt.retry_with_trim && !opt.trim) queue.push_back({{}, true});
  queue_children({{}, opt.trim}, plan.split_choices, queue);
  size_t tried = 0;
  std::string failures;  // why each retry stopped; then the one that verified
  std::optional<LoopOutcome> found;
  std::optional<Meshes> found_meshes;
  while (!queue.empty() && tried < static_cast<size_t>(opt.split_retries) && !found) {
    const Retry retry = std::move(queue.front());
    queue.pop_front();
    const LoopChoices choices{retry.skip, true, {}};
    ExtractOptions o = opt;
    o.trim = retry.trim;
    ++tried;
    Meshes work = input;
    // The job's context: a retry can be cancelled, and its progress runs
    // from 0 again. Abandoned retries warn nothing (no collapse).
    auto run = run_loop(work.tets, work.tet_region, work.region_label, work.set, o, choices, ctx);
    if (!run.ok()) return run.error();
    if (run->plan.verified) {
      run->plan.retried_with_trim = retry.trim && !opt.trim;
      found = std::move(*run);
      found_meshes = std::move(work);
      failures = describe(retry);
    } else {
      failures += "; " + describe(retry) + ": " + run->plan.message;
      queue_children(retry, run->plan.split_choices, queue);
    }
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (found) {
    tets = std::move(found_meshes->tets);
    tet_region = std::move(found_meshes->tet_region);
    region_label = std::move(found_meshes->region_label);
    set = std::move(found_meshes->set);
    ctx.warn("extraction: the greedy plan failed (" + plan.message + "); retry " +
             std::to_string(tried) + " (" + failures + ") verified");
    plan = std::move(found->plan);
  } else if (tried > 0) {
    ctx.warn("extraction: " + std::to_string(tried) + " retries did not verify either" + failures);
  }
  plan.split_retries = tried;
  plan.step_seconds.retries = seconds;
  return {};
}

}  // namespace
}  // namespace volseg::extract

namespace volseg {

Result<ExtractionPlan> refine_extraction(TetMesh& tets, std::vector<uint32_t>& tet_region,
                                         std::vector<uint32_t>& region_label, PartSet& set,
                                         const ExtractOptions& opt, Context& ctx) {
  const auto t_start = std::chrono::steady_clock::now();
  if (Status s = extract::check_options(opt); !s) return s.error();
  if (Status s = extract::check_inputs(tets, tet_region, region_label, set); !s) return s.error();
  // The part set carries the geometry (a smoothing stage moves its vertices).
  tets.positions = set.positions;
  std::optional<extract::InputCopy> input;
  extract::LoopChoices greedy_choices;
  if (opt.split_retries > 0) {
    input.emplace(tets, tet_region, region_label, set);
    greedy_choices.before_change = [&input] { input->wait(); };
  }
  auto greedy = extract::run_loop(tets, tet_region, region_label, set, opt, greedy_choices, ctx);
  if (!greedy.ok()) return greedy.error();
  ExtractionPlan plan = std::move(greedy->plan);
  if (!plan.verified && input) {
    if (Status s = extract::search_splits(input->get(), tets, tet_region, region_label, set, plan, opt, ctx);
        !s)
      return s.error();
  }
  if (!plan.verified) ctx.warn("extraction: " + plan.message);
  plan.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return plan;
}

}  // namespace volseg
