// The collapse's outer rule inside a flat patch (tet_edit/collapse.h): a
// vertex whose outer faces all lie on input triangles of one label that are
// exactly coplanar (CGAL's exact predicate on the input's own corners) may
// move along an outer edge anywhere in that plane, not only inside one input
// triangle or along the edge between two; one whose input triangles lie in
// two such planes moves along the crease between them. Its faces stay in
// their planes and cover what they covered (the tets stay positive, so no
// face folds over in its plane), so the outer surface stays the input's.
// (By planes, not by input triangles, since moved faces keep their records:
// a cut point on a crease gathers faces of several triangles of each plane.)
// Where an interface meets the outer surface across a flat patch that the
// input triangulated with slivers (the KiCad LQFP's leads), the cut points on
// the slivers' long edges are a few tenths of a millimetre apart, each on
// another input edge: their collapses, refused by the edge rule, are what
// remove the needles there.
// Part of the Collapser (tet_edit/collapser.h).
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <algorithm>

#include "tet_edit/collapser.h"

namespace volseg::tet_edit::detail {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;

// Each input triangle's corners, read from the outer faces as the pass
// starts: a vertex on three or more input triangles is a corner of each (a
// point inside a triangle is on one, one on an edge on two).
void Collapser::find_input_corners() {
  inputs_.clear();
  for (const Outer& of : outer_) inputs_.push_back(of.record.input_face);
  std::sort(inputs_.begin(), inputs_.end());
  inputs_.erase(std::unique(inputs_.begin(), inputs_.end()), inputs_.end());
  input_corners_.assign(inputs_.size(), {});
  faces_of_input_.assign(inputs_.size(), {});
  input_corner_.assign(outers_.size(), 0);
  std::vector<uint32_t> inputs;
  for (uint32_t v = 0; v < outers_.size(); ++v) {
    inputs.clear();
    for (uint32_t f : outers_[v]) inputs.push_back(outer_[f].record.input_face);
    std::sort(inputs.begin(), inputs.end());
    inputs.erase(std::unique(inputs.begin(), inputs.end()), inputs.end());
    if (inputs.size() < 3) continue;  // (faces_of_input_ is filled below, from every face)
    input_corner_[v] = 1;
    for (uint32_t f : outers_[v]) {
      InputCorners& c = input_corners_[input_slot(outer_[f].record.input_face)];
      c.label = outer_[f].record.label;
      if (c.n < 3 && std::find(c.v.begin(), c.v.begin() + c.n, v) == c.v.begin() + c.n) c.v[c.n++] = v;
    }
  }
  for (uint32_t f = 0; f < outer_.size(); ++f) faces_of_input_[input_slot(outer_[f].record.input_face)].push_back(f);
}

// The slot of an input triangle of the outer faces as the pass starts (a
// face's record never changes), or inputs_.size().
size_t Collapser::input_slot(uint32_t input) const {
  const auto it = std::lower_bound(inputs_.begin(), inputs_.end(), input);
  return it != inputs_.end() && *it == input ? static_cast<size_t>(it - inputs_.begin()) : inputs_.size();
}

// The two outer faces at edge ab, which the collapse of a onto b removes,
// leave another face on each of their input triangles: every input triangle
// keeps an outer face on its plane (check_partset counts one without as
// uncovered). Faces moved in a plane keep their records, so a sliver's last
// piece may be one that lies mostly on its neighbour. (An undone split
// leaves its faces' indices in faces_of_input_: past outer_'s end, or
// reused by a later split's faces on another triangle.)
bool Collapser::keeps_input_covered(uint32_t a, uint32_t b) const {
  std::array<uint32_t, 2> dying{kPad, kPad};
  int n = 0;
  for (uint32_t f : outers_[a]) {
    const auto& w = outer_[f].v;
    if ((w[0] == b || w[1] == b || w[2] == b) && n < 2) dying[n++] = f;
  }
  for (int k = 0; k < n; ++k) {
    const uint32_t input = outer_[dying[k]].record.input_face;
    const size_t slot = input_slot(input);
    if (slot == inputs_.size()) return false;
    bool other = false;
    for (uint32_t f : faces_of_input_[slot])
      if (f < outer_.size() && f != dying[0] && f != dying[1] && outer_[f].alive &&
          outer_[f].record.input_face == input && (other = true))
        break;
    if (!other) return false;
  }
  return true;
}

// Input triangles i and j are of one label and exactly in one plane (false
// when either's corners are not all known).
bool Collapser::one_input_plane(uint32_t i, uint32_t j) const {
  if (i == j) return true;
  const size_t si = input_slot(i), sj = input_slot(j);
  if (si == inputs_.size() || sj == inputs_.size()) return false;
  const InputCorners &ci = input_corners_[si], &cj = input_corners_[sj];
  if (ci.n < 3 || cj.n < 3 || ci.label != cj.label) return false;
  auto point = [&](uint32_t v) {
    const Vec3& p = m_.positions[v];
    return K::Point_3(p[0], p[1], p[2]);
  };
  const auto& a = ci.v;
  if (CGAL::collinear(point(a[0]), point(a[1]), point(a[2]))) return false;
  for (uint32_t v : cj.v)
    if (CGAL::orientation(point(a[0]), point(a[1]), point(a[2]), point(v)) != CGAL::COPLANAR) return false;
  return true;
}

// The outer rule by planes (outer_stays): a, off the input's corners, with
// its input triangles in one plane of one label moves anywhere in it; in
// two, only along the crease between them (ab's two faces one in each).
// Triangles whose corners are not known are each a plane of their own,
// which is the rule by input triangles.
bool Collapser::planes_allow(uint32_t a, const std::vector<uint32_t>& inputs,
                             const std::vector<uint32_t>& across) const {
  if (input_corner_[a]) return false;
  std::vector<uint32_t> planes;  // one input triangle of each plane at a
  auto plane_of = [&](uint32_t i) {
    for (size_t k = 0; k < planes.size(); ++k)
      if (one_input_plane(planes[k], i)) return k;
    planes.push_back(i);
    return planes.size() - 1;
  };
  for (uint32_t i : inputs) plane_of(i);
  if (planes.size() == 1) return true;
  return planes.size() == 2 && plane_of(across[0]) != plane_of(across[1]);
}

}  // namespace volseg::tet_edit::detail
