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

bool BoxesOverlap(const OrientedBox& a, const OrientedBox& b) {
  const auto ca = a.Corners(), cb = b.Corners();
  for (const OrientedBox* box : {&a, &b}) {
    const Vec2 axes[2] = {{std::cos(box->heading), std::sin(box->heading)},
                          {-std::sin(box->heading), std::cos(box->heading)}};
    for (const Vec2& axis : axes) {
      double amin = kInfinity, amax = -kInfinity, bmin = kInfinity, bmax = -kInfinity;
      for (const Vec2& p : ca) amin = std::min(amin, Dot(p, axis)), amax = std::max(amax, Dot(p, axis));
      for (const Vec2& p : cb) bmin = std::min(bmin, Dot(p, axis)), bmax = std::max(bmax, Dot(p, axis));
      if (amax < bmin || bmax < amin) return false;
    }
  }
  return true;
}

double BoxDistance(const OrientedBox& a, const OrientedBox& b) {
  const BoxSeparation s = SeparateBoxes(a, b);
  return std::max(0.0, s.distance);
}

BoxSeparation SeparateBoxes(const OrientedBox& a, const OrientedBox& b) {
  const auto ca = a.Corners(), cb = b.Corners();
  BoxSeparation out;
  if (BoxesOverlap(a, b)) {
    // Least-overlap axis of the four box axes; oriented from b to a.
    double best = kInfinity;
    for (const OrientedBox* box : {&a, &b}) {
      const Vec2 axes[2] = {{std::cos(box->heading), std::sin(box->heading)},
                            {-std::sin(box->heading), std::cos(box->heading)}};
      for (Vec2 axis : axes) {
        double amin = kInfinity, amax = -kInfinity, bmin = kInfinity, bmax = -kInfinity;
        for (const Vec2& p : ca) amin = std::min(amin, Dot(p, axis)), amax = std::max(amax, Dot(p, axis));
        for (const Vec2& p : cb) bmin = std::min(bmin, Dot(p, axis)), bmax = std::max(bmax, Dot(p, axis));
        const double push_pos = bmax - amin;  // move a along +axis to separate
        const double push_neg = amax - bmin;  // move a along -axis
        if (push_pos < best) best = push_pos, out.normal = axis;
        if (push_neg < best) best = push_neg, out.normal = -1.0 * axis;
      }
    }
    out.distance = -best;
    return out;
  }
  double d = kInfinity;
  Vec2 pa, pb;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      const Vec2 qb = ClosestOnSegment(ca[i], cb[j], cb[(j + 1) % 4]);
      const double d1 = Distance(ca[i], qb);
      if (d1 < d) d = d1, pa = ca[i], pb = qb;
      const Vec2 qa = ClosestOnSegment(cb[i], ca[j], ca[(j + 1) % 4]);
      const double d2 = Distance(cb[i], qa);
      if (d2 < d) d = d2, pa = qa, pb = cb[i];
    }
  out.distance = d;
  const Vec2 n = pa - pb;
  const double len = Norm(n);
  out.normal = len > 1e-12 ? (1.0 / len) * n : (1.0 / std::max(Norm(a.center - b.center), 1e-12)) * (a.center - b.center);
  return out;
}

}  // namespace cogdrive
