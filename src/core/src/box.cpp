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

std::array<Vec2, 4> OrientedBox::Corners() const { return BoxFrame::Of(*this).corners; }

BoxFrame BoxFrame::Of(const OrientedBox& box) { return Of(box, {std::cos(box.heading), std::sin(box.heading)}); }

BoxFrame BoxFrame::Of(const OrientedBox& box, Vec2 f) {
  const Vec2 l{-f.y, f.x};
  const double hl = 0.5 * box.length_m, hw = 0.5 * box.width_m;
  const Vec2 a = hl * f, b = hw * l;
  return {box.center, {box.center + a + b, box.center - a + b, box.center - a - b, box.center + a - b}, {f, l}, hl, hw};
}

namespace {
// Separating-axis test on the four box axes; with `depth`, the least overlap (push a along
// +normal to separate). A box's extent along a unit axis n is its centre's +- (half length
// |f.n| + half width |l.n|).
bool Overlap(const BoxFrame& fa, const BoxFrame& fb, double* depth, Vec2* normal) {
  double best = kInfinity;
  const Vec2 d = fa.center - fb.center;
  for (const BoxFrame* frame : {&fa, &fb})
    for (const Vec2& axis : frame->axes) {
      const double ra = fa.half_length * std::abs(Dot(fa.axes[0], axis)) + fa.half_width * std::abs(Dot(fa.axes[1], axis));
      const double rb = fb.half_length * std::abs(Dot(fb.axes[0], axis)) + fb.half_width * std::abs(Dot(fb.axes[1], axis));
      const double c = Dot(d, axis);  // a's centre less b's along the axis
      const double push_pos = rb + ra - c, push_neg = ra + rb + c;  // b_max - a_min, a_max - b_min
      if (push_pos < 0 || push_neg < 0) return false;
      if (depth) {
        if (push_pos < best) best = push_pos, *normal = axis;
        if (push_neg < best) best = push_neg, *normal = -1.0 * axis;
      }
    }
  if (depth) *depth = best;
  return true;
}

// Closest point of box `to` to point p (outside it), as p less that point: p in the box's
// own frame, clamped to its half extents.
Vec2 FromBox(Vec2 p, const BoxFrame& to) {
  const Vec2 d = p - to.center;
  const double u = Dot(d, to.axes[0]), v = Dot(d, to.axes[1]);
  const double eu = u - std::clamp(u, -to.half_length, to.half_length);
  const double ev = v - std::clamp(v, -to.half_width, to.half_width);
  return eu * to.axes[0] + ev * to.axes[1];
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
  BoxSeparation out;
  double depth = 0.0;
  if (Overlap(fa, fb, &depth, &out.normal)) {
    out.distance = -depth;
    return out;
  }
  // Disjoint: the closest pair has a corner of one box, so the gap is the smallest distance
  // from a corner of either box to the other box (pa - pb: from b's point to a's).
  double d2 = kInfinity;
  Vec2 n{0.0, 0.0};
  for (int i = 0; i < 4; ++i) {
    const Vec2 ea = FromBox(fa.corners[i], fb);  // a's corner less b's closest point
    const double da = Dot(ea, ea);
    if (da < d2) d2 = da, n = ea;
    const Vec2 eb = FromBox(fb.corners[i], fa);  // b's corner less a's closest point
    const double db = Dot(eb, eb);
    if (db < d2) d2 = db, n = -1.0 * eb;
  }
  out.distance = std::sqrt(d2);
  const double len = out.distance;
  out.normal = len > 1e-12 ? (1.0 / len) * n
                           : (1.0 / std::max(Norm(fa.center - fb.center), 1e-12)) * (fa.center - fb.center);
  return out;
}

}  // namespace cogdrive
