#include "cogdrive/planner/vehicle.h"

#include <algorithm>
#include <cmath>

namespace cogdrive::planner {

namespace {
bool Fail(std::string* why, const std::string& msg) {
  if (why) *why = msg;
  return false;
}
bool Positive(double x) { return x > 0 && std::isfinite(x); }
}  // namespace

bool VehicleLimits::IsValid(std::string* why) const {
  if (!Positive(max_speed_mps)) return Fail(why, "limits.max_speed_mps: must be > 0");
  if (!Positive(max_acceleration)) return Fail(why, "limits.max_acceleration: must be > 0");
  if (!Positive(max_deceleration)) return Fail(why, "limits.max_deceleration: must be > 0");
  if (!Positive(max_jerk)) return Fail(why, "limits.max_jerk: must be > 0");
  if (!Positive(max_steering_rad) || max_steering_rad >= 1.5)
    return Fail(why, "limits.max_steering_rad: must be in (0, 1.5)");
  if (!Positive(max_steering_rate)) return Fail(why, "limits.max_steering_rate: must be > 0");
  if (!Positive(max_curvature)) return Fail(why, "limits.max_curvature: must be > 0");
  if (!(max_lateral_acceleration >= 0) || !std::isfinite(max_lateral_acceleration))
    return Fail(why, "limits.max_lateral_acceleration: must be >= 0 (0: no bound)");
  return true;
}

bool EgoGeometry::IsValid(std::string* why) const {
  if (!Positive(length_m) || !Positive(width_m) || !Positive(wheelbase_m))
    return Fail(why, "geometry: length_m, width_m, wheelbase_m must be > 0");
  return true;
}

double SteeringBound(const VehicleLimits& limits, const EgoGeometry& geometry) {
  return std::min(limits.max_steering_rad, std::atan(limits.max_curvature * geometry.wheelbase_m));
}

double SteeringBoundAt(const VehicleLimits& limits, const EgoGeometry& geometry, double v,
                       double from, double dt) {
  return SteeringBoundAt(SteeringBound(limits, geometry), limits, geometry, v, from, dt);
}

double SteeringBoundAt(double bound, const VehicleLimits& limits, const EgoGeometry& geometry, double v,
                       double from, double dt) {
  if (!(limits.max_lateral_acceleration > 0) || !(v > 0)) return bound;
  const double reachable = std::abs(from) - limits.max_steering_rate * dt;
  if (reachable >= bound) return bound;  // min(bound, max(lateral, reachable)) whatever lateral is
  const double lateral = std::atan(limits.max_lateral_acceleration * geometry.wheelbase_m / (v * v));
  return std::min(bound, std::max(lateral, reachable));
}

StateTrig StateTrig::Of(const StateVector& z) { return {std::cos(z[3]), std::sin(z[3]), std::tan(z[5])}; }

StateVector ToState(const EgoState& ego) {
  StateVector z;
  z << ego.x, ego.y, ego.v, ego.heading, ego.acceleration, ego.steering;
  return z;
}

StateVector Step(const StateVector& z, const InputVector& u, double dt, double wheelbase_m) {
  return Step(z, u, dt, wheelbase_m, StateTrig::Of(z));
}

StateVector Step(const StateVector& z, const InputVector& u, double dt, double wheelbase_m, const StateTrig& trig) {
  StateVector n;
  n[0] = z[0] + dt * z[2] * trig.cos_psi;
  n[1] = z[1] + dt * z[2] * trig.sin_psi;
  n[2] = z[2] + dt * z[4];
  n[3] = z[3] + dt * z[2] * trig.tan_delta / wheelbase_m;
  n[4] = z[4] + dt * u[0];
  n[5] = z[5] + dt * u[1];
  return n;
}

void Linearize(const StateVector& z, const InputVector& u, double dt, double wheelbase_m,
               StateMatrix* A, ControlMatrix* B) {
  Linearize(z, u, dt, wheelbase_m, StateTrig::Of(z), A, B);
}

void Linearize(const StateVector& z, const InputVector& /*u*/, double dt, double wheelbase_m, const StateTrig& trig,
               StateMatrix* A, ControlMatrix* B) {
  const double c = trig.cos_psi, s = trig.sin_psi, t = trig.tan_delta;
  A->setIdentity();
  (*A)(0, 2) = dt * c;
  (*A)(0, 3) = -dt * z[2] * s;
  (*A)(1, 2) = dt * s;
  (*A)(1, 3) = dt * z[2] * c;
  (*A)(2, 4) = dt;
  (*A)(3, 2) = dt * t / wheelbase_m;
  (*A)(3, 5) = dt * z[2] * (1.0 + t * t) / wheelbase_m;
  B->setZero();
  (*B)(4, 0) = dt;
  (*B)(5, 1) = dt;
}

}  // namespace cogdrive::planner
