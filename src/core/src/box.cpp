#include "cogdrive/core/box.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cogdrive {

namespace {
constexpr double kInfinity = std::numeric_limits<double>::infinity();

// Closest point of segment [a, b] to p.
Vec2 ClosestOnSegment(Vec2 p, Vec2 a, Vec2 b) {
  const Vec2 ab = b - a;
  const double len2 = Dot(ab, ab);
  const double u = len2 > 0 ? std::clamp(Dot(p - a, ab) / len2, 0.0, 1.0) : 0.0;
  return a + u * ab;
}
}  // namespace

double PointSegmentDistance(Vec2 p, Vec2 a, Vec2 b) { return Distance(p, ClosestOnSegment(p, a, b)); }

std::array<Vec2, 4> OrientedBox::Corners() const {
  const Vec2 f{std::cos(heading), std::sin(heading)}, l{-f.y, f.x};
  const Vec2 a = 0.5 * length_m * f, b = 0.5 * width_m * l;
  return {center + a + b, center - a + b, center - a - b, center + a - b};
}

BoxFrame BoxFrame::Of(const OrientedBox& box) {
  const Vec2 f{std::cos(box.heading), std::sin(box.heading)}, l{-f.y, f.x};
  const Vec2 a = 0.5 * box.length_m * f, b = 0.5 * box.width_m * l;
  return {box.center, {box.center + a + b, box.center - a + b, box.center - a - b, box.center + a - b}, {f, l}};
}

namespace {
// Separating-axis test; with `depth`, the least overlap (push a along +normal to separate).
bool Overlap(const BoxFrame& fa, const BoxFrame& fb, double* depth, Vec2* normal) {
  double best = kInfinity;
  for (const BoxFrame* frame : {&fa, &fb})
    for (const Vec2& axis : frame->axes) {
      double amin = kInfinity, amax = -kInfinity, bmin = kInfinity, bmax = -kInfinity;
      for (const Vec2& p : fa.corners) {
        const double d = Dot(p, axis);
        amin = std::min(amin, d), amax = std::max(amax, d);
      }
      for (const Vec2& p : fb.corners) {
        const double d = Dot(p, axis);
        bmin = std::min(bmin, d), bmax = std::max(bmax, d);
      }
      if (amax < bmin || bmax < amin) return false;
      if (depth) {
        const double push_pos = bmax - amin, push_neg = amax - bmin;
        if (push_pos < best) best = push_pos, *normal = axis;
        if (push_neg < best) best = push_neg, *normal = -1.0 * axis;
      }
    }
  if (depth) *depth = best;
  return true;
}
}  // namespace

bool BoxesOverlap(const OrientedBox& a, const OrientedBox& b) {
  return Overlap(BoxFrame::Of(a), BoxFrame::Of(b), nullptr, nullptr);
}

double BoxDistance(const OrientedBox& a, const OrientedBox& b) {
  const BoxSeparation s = SeparateBoxes(a, b);
  return std::max(0.0, s.distance);
}

BoxSeparation SeparateBoxes(const OrientedBox& a, const OrientedBox& b) {
  return SeparateBoxes(BoxFrame::Of(a), BoxFrame::Of(b));
}

BoxSeparation SeparateBoxes(const BoxFrame& fa, const BoxFrame& fb) {
  const auto &ca = fa.corners, &cb = fb.corners;
  BoxSeparation out;
  double depth = 0.0;
  if (Overlap(fa, fb, &depth, &out.normal)) {
    out.distance = -depth;
    return out;
  }
  double d2 = kInfinity;
  Vec2 pa, pb;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      const Vec2 qb = ClosestOnSegment(ca[i], cb[j], cb[(j + 1) % 4]);
      const Vec2 e1 = ca[i] - qb;
      const double d1 = Dot(e1, e1);
      if (d1 < d2) d2 = d1, pa = ca[i], pb = qb;
      const Vec2 qa = ClosestOnSegment(cb[i], ca[j], ca[(j + 1) % 4]);
      const Vec2 e2 = qa - cb[i];
      const double dd = Dot(e2, e2);
      if (dd < d2) d2 = dd, pa = qa, pb = cb[i];
    }
  out.distance = std::sqrt(d2);
  const Vec2 n = pa - pb;
  const double len = Norm(n);
  out.normal = len > 1e-12 ? (1.0 / len) * n
                           : (1.0 / std::max(Norm(fa.center - fb.center), 1e-12)) * (fa.center - fb.center);
  return out;
}

}  // namespace cogdrive
