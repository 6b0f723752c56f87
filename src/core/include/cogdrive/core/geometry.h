// cogdrive/core/geometry.h — 2-D points, poses and angle helpers.
//
// Units: metres and radians. Angles are counter-clockwise from the +x axis of the frame they
// are expressed in (the city / map frame unless a function says otherwise).
#pragma once

#include <cmath>
#include <vector>

namespace cogdrive {

constexpr double kPi = 3.14159265358979323846;

struct Vec2 {
  double x = 0.0;
  double y = 0.0;
};

inline Vec2 operator+(Vec2 a, Vec2 b) { return {a.x + b.x, a.y + b.y}; }
inline Vec2 operator-(Vec2 a, Vec2 b) { return {a.x - b.x, a.y - b.y}; }
inline Vec2 operator*(double s, Vec2 a) { return {s * a.x, s * a.y}; }
inline Vec2 operator*(Vec2 a, double s) { return {s * a.x, s * a.y}; }
inline double Dot(Vec2 a, Vec2 b) { return a.x * b.x + a.y * b.y; }
inline double Cross(Vec2 a, Vec2 b) { return a.x * b.y - a.y * b.x; }
// sqrt(x^2 + y^2): no overflow guard (std::hypot's costs a third of a planning cycle);
// metric coordinates are far from overflow.
inline double Norm(Vec2 a) { return std::sqrt(a.x * a.x + a.y * a.y); }
inline double Distance(Vec2 a, Vec2 b) { return Norm(a - b); }

// Wraps an angle to [-pi, pi).
inline double WrapAngle(double a) {
  a += kPi;
  // fmod is exact: for |a| < 2 pi it returns a itself, so the call is skipped there.
  if (!(std::abs(a) < 2.0 * kPi)) a = std::fmod(a, 2.0 * kPi);
  if (a < 0) a += 2.0 * kPi;
  return a - kPi;
}

// A rigid 2-D pose: position in the parent frame and heading (rad) of the local +x axis.
struct Pose2 {
  Vec2 position;
  double heading = 0.0;

  // Point given in this pose's local frame -> parent frame.
  Vec2 ToParent(Vec2 local) const {
    const double c = std::cos(heading), s = std::sin(heading);
    return {position.x + c * local.x - s * local.y, position.y + s * local.x + c * local.y};
  }
  // Point in the parent frame -> this pose's local frame.
  Vec2 ToLocal(Vec2 parent) const {
    const double c = std::cos(heading), s = std::sin(heading);
    const Vec2 d = parent - position;
    return {c * d.x + s * d.y, -s * d.x + c * d.y};
  }
};

using Polyline = std::vector<Vec2>;

inline bool IsFinite(Vec2 p) { return std::isfinite(p.x) && std::isfinite(p.y); }

}  // namespace cogdrive
