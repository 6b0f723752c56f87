#include "reference_path.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "cogdrive/map/polyline.h"

namespace cogdrive::planner {

namespace {
constexpr double kCurvatureSmoothing_m = 5.0;  // half-width of the moving average for the cap
}  // namespace

void ReferencePath::Build(const Corridor& corridor, Vec2 origin, double spacing_m,
                          double max_lateral_accel, double comfort_decel) {
  const Polyline line = ResampleBySpacing(corridor.centerline, spacing_m);
  p_.clear();
  s_.clear();
  left_.clear();
  right_.clear();
  heading_.clear();
  for (const Vec2& q : line) {
    if (!p_.empty() && Distance(p_.back(), q - origin) < 1e-6) continue;
    p_.push_back(q - origin);
  }
  if (p_.size() < 2) {  // degenerate path: a short segment along +x
    const Vec2 q = p_.empty() ? Vec2{} : p_[0];
    p_ = {q, q + Vec2{1.0, 0.0}};
  }
  Polyline left, right;
  for (const Vec2& q : corridor.left_boundary) left.push_back(q - origin);
  for (const Vec2& q : corridor.right_boundary) right.push_back(q - origin);
  double s = 0.0;
  for (size_t i = 0; i < p_.size(); ++i) {
    if (i > 0) s += Distance(p_[i - 1], p_[i]);
    s_.push_back(s);
    const size_t j = std::min(i, p_.size() - 2);
    const Vec2 d = p_[j + 1] - p_[j];
    heading_.push_back(std::atan2(d.y, d.x));
    left_.push_back(left.empty() ? 0.0 : cogdrive::Project(left, p_[i]).distance);
    right_.push_back(right.empty() ? 0.0 : cogdrive::Project(right, p_[i]).distance);
  }
  // Curvature from the path smoothed by a moving average over +-kCurvatureSmoothing_m
  // (ends shortened symmetrically), then over +-2 samples of its heading; its speed cap;
  // then a backward pass so the cap falls no faster than braking at comfort_decel allows.
  // The smoothing is for the cap only: lane polylines jog by a few degrees where segments
  // join (a 3 deg S-jog over 6 m on a straight generated highway read as a 60 m radius and
  // capped 28 m/s to 13.5), which no car follows at speed; a real curve keeps its curvature
  // (an arc of radius R reads as R - O(W^2 / R), slightly tighter: the cap errs low).
  const int n = static_cast<int>(p_.size());
  start_deceleration_ = 0.0;
  raw_cap_.clear();
  speed_cap_.clear();
  if (!(max_lateral_accel > 0)) return;
  std::vector<Vec2> smooth(n);
  for (int i = 0; i < n; ++i) {
    int lo = i, hi = i;
    while (lo > 0 && hi < n - 1 && s_[i] - s_[lo - 1] <= kCurvatureSmoothing_m &&
           s_[hi + 1] - s_[i] <= kCurvatureSmoothing_m)
      --lo, ++hi;
    Vec2 sum{0.0, 0.0};
    for (int j = lo; j <= hi; ++j) sum = sum + p_[j];
    smooth[i] = (1.0 / (hi - lo + 1)) * sum;
  }
  std::vector<double> smooth_heading(n, 0.0);
  for (int i = 0; i < n; ++i) {
    const int j = std::min(i, n - 2);
    const Vec2 d = smooth[j + 1] - smooth[j];
    smooth_heading[i] = Norm(d) > 1e-9 ? std::atan2(d.y, d.x) : heading_[i];
  }
  speed_cap_.assign(n, 1e3);
  for (int i = 0; i < n; ++i) {
    const int a = std::max(0, i - 2), b = std::min(n - 1, i + 2);
    const double ds = s_[b] - s_[a];
    if (b - a < 2 || ds < 1e-6) continue;
    const double kappa = std::abs(WrapAngle(smooth_heading[std::min(b, n - 2)] - smooth_heading[a])) / ds;
    if (kappa > 1e-6) speed_cap_[i] = std::sqrt(max_lateral_accel / kappa);
  }
  raw_cap_ = speed_cap_;
  for (int i = n - 2; i >= 0; --i)
    speed_cap_[i] = std::min(speed_cap_[i], std::sqrt(speed_cap_[i + 1] * speed_cap_[i + 1] +
                                                      2.0 * comfort_decel * (s_[i + 1] - s_[i])));
}

double ReferencePath::SpeedCap(double s) const {
  if (speed_cap_.empty()) return 1e3;
  const auto it = std::upper_bound(s_.begin(), s_.end(), s);
  const int i = std::clamp(static_cast<int>(it - s_.begin()) - 1, 0, static_cast<int>(s_.size()) - 1);
  const double cap = speed_cap_[i];
  if (start_deceleration_ > 0 && s > start_s_)
    return std::max(cap, std::sqrt(std::max(0.0, start_v_ * start_v_ - 2.0 * start_deceleration_ * (s - start_s_))));
  return cap;
}

void ReferencePath::SetStart(double s0, double v0) {
  start_deceleration_ = 0.0;  // SpeedCap below is the built cap
  start_s_ = s0;
  start_v_ = v0;
  if (v0 > SpeedCap(s0)) start_deceleration_ = RequiredDeceleration(s0, v0);
}

double ReferencePath::RequiredDeceleration(double s0, double v0) const {
  double b = 0.0;
  for (size_t j = 0; j < raw_cap_.size(); ++j) {
    if (s_[j] <= s0 || raw_cap_[j] >= v0) continue;
    b = std::max(b, (v0 * v0 - raw_cap_[j] * raw_cap_[j]) / (2.0 * std::max(s_[j] - s0, 1.0)));
  }
  return b;
}

Vec2 ReferencePath::PointAt(double s) const {
  const auto it = std::upper_bound(s_.begin(), s_.end(), s);
  int i = static_cast<int>(it - s_.begin()) - 1;
  i = std::clamp(i, 0, num_segments() - 1);
  const double len = s_[i + 1] - s_[i];
  const double u = len > 0 ? (s - s_[i]) / len : 0.0;  // extrapolates beyond the ends
  return p_[i] + u * (p_[i + 1] - p_[i]);
}

ReferencePath::Point ReferencePath::Project(Vec2 q, int* hint) const {
  const int n = num_segments();
  auto dist2 = [&](int i, double* u) {
    const Vec2 d = p_[i + 1] - p_[i];
    const double len2 = Dot(d, d);
    double t = len2 > 0 ? Dot(q - p_[i], d) / len2 : 0.0;
    t = std::clamp(t, 0.0, 1.0);
    if (u) *u = t;
    const Vec2 c = p_[i] + t * d;
    return Dot(q - c, q - c);
  };
  int i = std::clamp(*hint, 0, n - 1);
  double best = dist2(i, nullptr);
  for (bool moved = true; moved;) {
    moved = false;
    if (i + 1 < n) {
      const double d = dist2(i + 1, nullptr);
      if (d <= best) {
        best = d;
        ++i;
        moved = true;
        continue;
      }
    }
    if (i > 0) {
      const double d = dist2(i - 1, nullptr);
      if (d < best) {
        best = d;
        --i;
        moved = true;
      }
    }
  }
  *hint = i;
  const Vec2 d = p_[i + 1] - p_[i];
  const double len = std::max(Norm(d), 1e-12);
  double u = Dot(q - p_[i], d) / (len * len);
  // Clamp inside the path, except beyond its two ends where the end segment is extended.
  if (!(i == 0 && u < 0) && !(i == n - 1 && u > 1)) u = std::clamp(u, 0.0, 1.0);
  Point out;
  out.point = p_[i] + u * d;
  out.s = s_[i] + u * len;
  out.heading = heading_[i];
  out.normal = {-d.y / len, d.x / len};
  out.lateral = Dot(q - out.point, out.normal);
  const double w = std::clamp(u, 0.0, 1.0);
  out.left = left_[i] + w * (left_[i + 1] - left_[i]);
  out.right = right_[i] + w * (right_[i + 1] - right_[i]);
  return out;
}

ReferencePath::Point ReferencePath::ProjectNearest(Vec2 q, int* hint) const {
  const int n = num_segments();
  const double spacing = n > 0 && s_.back() > 0 ? s_.back() / n : 1.0;
  const int stride = std::max(1, static_cast<int>(4.0 / spacing));
  int best = 0;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (int i = 0; i <= n; i += stride) {
    const Vec2 d = q - p_[i];
    const double d2 = Dot(d, d);
    if (d2 < best_d2) best_d2 = d2, best = i;
  }
  *hint = std::min(best, n - 1);
  return Project(q, hint);
}

}  // namespace cogdrive::planner
