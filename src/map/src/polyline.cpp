#include "cogdrive/map/polyline.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cogdrive {

std::vector<double> CumulativeLength(const Polyline& line) {
  std::vector<double> s(line.size(), 0.0);
  for (size_t i = 1; i < line.size(); ++i) s[i] = s[i - 1] + Distance(line[i - 1], line[i]);
  return s;
}

double Length(const Polyline& line) {
  double total = 0.0;
  for (size_t i = 1; i < line.size(); ++i) total += Distance(line[i - 1], line[i]);
  return total;
}

namespace {
// Segment index i and fraction u such that the point at arc length s lies on [i, i+1].
void Locate(const std::vector<double>& cum, double s, size_t* i, double* u) {
  const size_t n = cum.size();
  s = std::clamp(s, 0.0, cum.back());
  size_t k = std::upper_bound(cum.begin(), cum.end(), s) - cum.begin();
  k = std::clamp<size_t>(k, 1, n - 1);
  *i = k - 1;
  const double len = cum[k] - cum[k - 1];
  *u = len > 0 ? (s - cum[k - 1]) / len : 0.0;
}
}  // namespace

Vec2 Interpolate(const Polyline& line, double s) {
  if (line.empty()) return {};
  if (line.size() == 1) return line[0];
  const auto cum = CumulativeLength(line);
  size_t i;
  double u;
  Locate(cum, s, &i, &u);
  return line[i] + u * (line[i + 1] - line[i]);
}

double HeadingAt(const Polyline& line, double s) {
  if (line.size() < 2) return 0.0;
  const auto cum = CumulativeLength(line);
  size_t i;
  double u;
  Locate(cum, s, &i, &u);
  // Skip zero-length segments forward, then backward.
  for (size_t k = i; k + 1 < line.size(); ++k) {
    const Vec2 d = line[k + 1] - line[k];
    if (Norm(d) > 0) return std::atan2(d.y, d.x);
  }
  for (size_t k = i; k > 0; --k) {
    const Vec2 d = line[k] - line[k - 1];
    if (Norm(d) > 0) return std::atan2(d.y, d.x);
  }
  return 0.0;
}

Polyline Resample(const Polyline& line, int n) {
  if (n < 2) n = 2;
  if (line.empty()) return {};
  const auto cum = CumulativeLength(line);
  const double total = cum.back();
  if (line.size() < 2 || total <= 0) return Polyline(n, line[0]);
  Polyline out(n);
  for (int k = 0; k < n; ++k) {
    size_t i;
    double u;
    Locate(cum, total * k / (n - 1), &i, &u);
    out[k] = line[i] + u * (line[i + 1] - line[i]);
  }
  out.back() = line.back();
  return out;
}

Polyline ResampleBySpacing(const Polyline& line, double spacing_m) {
  const double total = Length(line);
  if (line.size() < 2 || total <= 0 || !(spacing_m > 0)) return line;
  const int n = static_cast<int>(std::ceil(total / spacing_m - 1e-9)) + 1;
  return Resample(line, std::max(n, 2));
}

Projection Project(const Polyline& line, Vec2 p) {
  return ProjectWithin(line, p, -std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity());
}

namespace {

// Segment i from a along d (len2 = |d|^2, len = |d|, s0 its start's arc length): keeps the
// closer of *best and p's closest point on it.
inline void ClosestOnSegment(Vec2 a, Vec2 d, double len2, double len, double s0, int i, Vec2 p, Projection* best) {
  const double u = len2 > 0 ? std::clamp(Dot(p - a, d) / len2, 0.0, 1.0) : 0.0;
  const Vec2 q = a + u * d;
  const double dist = Distance(p, q);
  if (dist < best->distance) {
    best->distance = dist;
    best->point = q;
    best->s = s0 + u * len;
    best->segment = i;
    best->lateral = len > 0 ? Cross(d, p - a) / len : 0.0;
  }
}

}  // namespace

IndexedPolyline::IndexedPolyline(const Polyline& line) : line_(&line) {
  if (line.size() < 2) return;
  s_.assign(line.size(), 0.0);
  len_.assign(line.size() - 1, 0.0);
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    const Vec2 d = line[i + 1] - line[i];
    len_[i] = std::sqrt(Dot(d, d));
    s_[i + 1] = s_[i] + len_[i];
  }
}

Projection IndexedPolyline::Project(Vec2 p) const {
  return ProjectWithin(p, -std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity());
}

Projection IndexedPolyline::ProjectWithin(Vec2 p, double s_lo, double s_hi) const {
  const Polyline& line = *line_;
  if (line.size() < 2) return cogdrive::ProjectWithin(line, p, s_lo, s_hi);
  Projection best;
  best.distance = std::numeric_limits<double>::infinity();
  // Segment i overlaps [s_lo, s_hi] when s_[i + 1] >= s_lo and s_[i] <= s_hi.
  const size_t first = static_cast<size_t>(std::lower_bound(s_.begin() + 1, s_.end(), s_lo) - s_.begin()) - 1;
  for (size_t i = first; i + 1 < line.size() && !(s_[i] > s_hi); ++i) {  // NaN bounds: as ProjectWithin
    const Vec2 d = line[i + 1] - line[i];
    // A segment whose midpoint is farther from p than the best distance plus half its length
    // cannot be closer (the margin covers rounding): skipped, the same result.
    const Vec2 m = p - (line[i] + 0.5 * d);
    const double r = best.distance + 0.5 * len_[i] + 1e-6;
    if (Dot(m, m) > r * r) continue;
    ClosestOnSegment(line[i], d, Dot(d, d), len_[i], s_[i], static_cast<int>(i), p, &best);
  }
  return best;
}

Projection ProjectWithin(const Polyline& line, Vec2 p, double s_lo, double s_hi) {
  Projection best;
  if (line.empty()) return best;
  if (line.size() == 1) {
    best.point = line[0];
    best.distance = Distance(p, line[0]);
    return best;
  }
  best.distance = std::numeric_limits<double>::infinity();
  double s0 = 0.0;
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    const Vec2 a = line[i], d = line[i + 1] - line[i];
    const double len2 = Dot(d, d), len = std::sqrt(len2);
    if (s0 + len < s_lo || s0 > s_hi) {
      s0 += len;
      continue;
    }
    ClosestOnSegment(a, d, len2, len, s0, static_cast<int>(i), p, &best);
    s0 += len;
  }
  return best;
}

Polyline Reversed(const Polyline& line) { return Polyline(line.rbegin(), line.rend()); }

}  // namespace cogdrive
