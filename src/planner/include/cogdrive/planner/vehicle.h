// cogdrive/planner/vehicle.h — the ego's kinematic bicycle model, its limits and its
// box (footprint: an oriented box, cogdrive/core/box.h).
//
// State z = (x, y, v, heading, acceleration, steering), input u = (jerk, steering rate);
// map frame, SI units. Discretised by forward Euler at dt:
//   x'   = x + dt v cos(heading)        y' = y + dt v sin(heading)
//   v'   = v + dt a                     heading' = heading + dt v tan(steering) / wheelbase
//   a'   = a + dt jerk                  steering' = steering + dt steering_rate
// (x, y) is the box centre; the zero-slip form is adequate at the 0.1 s scale. Acceleration,
// steering and speed are linear in the inputs, so their limits hold exactly along a rollout;
// the lateral-acceleration limit is a steering bound at each node's speed (SteeringBoundAt).
#pragma once

#include <string>

#include "cogdrive/core/fields.h"
#include "cogdrive/planner/problem.h"
#include "cogdrive/planner/tree_qp.h"

namespace cogdrive::planner {

struct VehicleLimits : Fields<VehicleLimits> {
  double max_speed_mps = 30.0;         // v <= this (and v >= 0)
  double max_acceleration = 2.5;       // m/s^2, comfortable throttle
  double max_deceleration = 8.0;       // m/s^2 (> 0), emergency braking
  double max_jerk = 8.0;               // |da/dt| <= this, m/s^3
  double max_steering_rad = 0.6;       // |steering| <= this (about 34 deg)
  double max_steering_rate = 0.5;      // |d steering/dt| <= this, rad/s
  double max_curvature = 0.2;          // 1/m; with the wheelbase it caps |steering| too
  // v^2 |tan(steering)| / wheelbase <= this, m/s^2 (0: no bound): about what tyres give on
  // dry asphalt (0.8 g). Without it the kinematic bicycle turned at 29 m/s^2 at 30 m/s. 0.5 g,
  // where a kinematic bicycle stops being a consistent model (Polack et al., IV 2017), made
  // more fallbacks (docs/PLANNER.md, *A lateral-acceleration limit*). Lane following stays
  // below it: the speed reference's curve cap is 3 m/s^2.
  double max_lateral_acceleration = 8.0;
  bool IsValid(std::string* why) const;
  // The field list (core/fields.h; config files, PlannerOptions' "limits.*").
  template <class Self, class F>
  static void VisitFields(Self& o, F& f) {
    f("max_speed_mps", o.max_speed_mps);
    f("max_acceleration", o.max_acceleration);
    f("max_deceleration", o.max_deceleration);
    f("max_jerk", o.max_jerk);
    f("max_steering_rad", o.max_steering_rad);
    f("max_steering_rate", o.max_steering_rate);
    f("max_curvature", o.max_curvature);
    f("max_lateral_acceleration", o.max_lateral_acceleration);
  }
};

struct EgoGeometry {
  double length_m = 4.8;
  double width_m = 1.9;
  double wheelbase_m = 2.8;
  bool IsValid(std::string* why) const;
};

// The steering bound implied by max_steering_rad and max_curvature.
double SteeringBound(const VehicleLimits& limits, const EgoGeometry& geometry);
// The steering bound at speed v (m/s): SteeringBound, lowered to what
// max_lateral_acceleration allows at v. `from` (rad): the steering a step of dt (s) earlier;
// the bound is never below what the steering rate limit can reach from it, so a car that
// speeds up in a bend unwinds its steering at the rate limit instead of being clamped.
double SteeringBoundAt(const VehicleLimits& limits, const EgoGeometry& geometry, double v,
                       double from = 0.0, double dt = 0.0);
// The same with `bound` = SteeringBound(limits, geometry) already known (a constant of the
// limits; the same result, one arctangent fewer per call).
double SteeringBoundAt(double bound, const VehicleLimits& limits, const EgoGeometry& geometry, double v,
                       double from, double dt);

// The trigonometry of a state that Step and Linearize share: cos and sin of the heading, tan
// of the steering. Passing it gives the same results as computing it again.
struct StateTrig {
  double cos_psi, sin_psi, tan_delta;
  static StateTrig Of(const StateVector& z);
};

StateVector ToState(const EgoState& ego);
// z' = f(z, u) as above.
StateVector Step(const StateVector& z, const InputVector& u, double dt, double wheelbase_m);
StateVector Step(const StateVector& z, const InputVector& u, double dt, double wheelbase_m, const StateTrig& trig);
// Jacobians of Step at (z, u).
void Linearize(const StateVector& z, const InputVector& u, double dt, double wheelbase_m,
               StateMatrix* A, ControlMatrix* B);
void Linearize(const StateVector& z, const InputVector& u, double dt, double wheelbase_m, const StateTrig& trig,
               StateMatrix* A, ControlMatrix* B);

}  // namespace cogdrive::planner
