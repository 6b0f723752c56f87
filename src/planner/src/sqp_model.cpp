// Planner::Impl, part: The SQP's local model: the nonlinear rollout and the QP at an
// iterate (cost, linearised dynamics, soft corridor / collision / speed rows) with its
// exact-penalty merit.
#include "planner_impl.h"

namespace cogdrive::planner {

double Planner::Impl::Gap(const BoxFrame& ego, int a, int k, int n, double beyond) const {
  const AgentBox& ab = Agent(a, k, n);
  if (Distance(ego.center, ab.box.center) - ego_reach - ab.reach > beyond) return kInf;
  return SeparateBoxes(ego, Framed(a, k, n).frame).distance;
}

void Planner::Impl::Rollout(const std::vector<InputVector>& uin, std::vector<StateVector>* zout,
                            std::vector<InputVector>* uout) {
  const VehicleLimits& L = opt.limits;
  const double dt = opt.dt_s;
  steer_next.resize(nodes.size());
  for (size_t i = 0; i < nodes.size(); ++i) {
    // The node's state first (its parent's input is final), then its own input, clipped at
    // that state.
    if (i == 0) {
      (*zout)[0] = z_init;
    } else {
      const int p = nodes[i].parent;
      // One step from the parent: its bound at this node's speed is steer_next[p], the bound
      // StepClamped would compute (the same arguments).
      (*zout)[i] = nodes[i].span == 1 && child_span[p] == 1
                       ? StepClamped((*zout)[p], (*uout)[p], steer_next[p])
                       : StepSpan((*zout)[p], (*uout)[p], nodes[i].span, /*clamped=*/true);
    }
    InputVector ui = InputVector::Zero();
    if (has_children[i]) {
      const StateVector& zi = (*zout)[i];
      const double h = child_span[i] * dt;  // the input is held over the children's interval
      ui = uin[i];
      if (!ui.allFinite()) ui.setZero();
      const double jlo = std::max(-L.max_jerk, (-L.max_deceleration - zi[kA]) / h);
      const double jhi = std::min(L.max_jerk, (L.max_acceleration - zi[kA]) / h);
      // The steering bound at the next node's speed (v + h a, exactly what Step gives).
      steer_next[i] = SteeringBoundAt(steer_max, L, opt.geometry, zi[kV] + h * zi[kA], zi[kDelta], h);
      const double wlo = std::max(-L.max_steering_rate, (-steer_next[i] - zi[kDelta]) / h);
      const double whi = std::min(L.max_steering_rate, (steer_next[i] - zi[kDelta]) / h);
      ui[0] = std::clamp(ui[0], std::min(jlo, 0.0), std::max(jhi, 0.0));
      ui[1] = std::clamp(ui[1], std::min(wlo, 0.0), std::max(whi, 0.0));
    }
    (*uout)[i] = ui;
  }
}

StateVector Planner::Impl::StepClamped(const StateVector& z, const InputVector& u) const {
  // The next speed as Step computes it.
  return StepClamped(z, u, SteeringBoundAt(steer_max, opt.limits, opt.geometry, z[kV] + opt.dt_s * z[kA], z[kDelta], opt.dt_s));
}

StateVector Planner::Impl::StepClamped(const StateVector& z, const InputVector& u, double steer_at) const {
  const VehicleLimits& L = opt.limits;
  StateVector zn = Step(z, u, opt.dt_s, opt.geometry.wheelbase_m);
  zn[kA] = std::clamp(zn[kA], -L.max_deceleration, L.max_acceleration);
  zn[kDelta] = std::clamp(zn[kDelta], -steer_at, steer_at);
  zn[kV] = std::max(zn[kV], 0.0);  // at rest the brakes hold the car (as the plant does)
  return zn;
}

StateVector Planner::Impl::BackStep(const StateVector& z, int steps) const {
  // The bicycle model's step run backwards with the state's own speed, acceleration and
  // steering (the steering rate over a step is ignored): within a few centimetres of the
  // forward rollout over 0.1-0.2 s, and a function of the one state.
  const double dt = opt.dt_s, L = opt.geometry.wheelbase_m;
  StateVector b = z;
  for (int j = 0; j < steps; ++j) {
    b[kV] = std::max(0.0, b[kV] - dt * b[kA]);
    b[kPsi] -= dt * b[kV] * std::tan(b[kDelta]) / L;
    b[kX] -= dt * b[kV] * std::cos(b[kPsi]);
    b[kY] -= dt * b[kV] * std::sin(b[kPsi]);
  }
  return b;
}

StateVector Planner::Impl::StepSpan(const StateVector& z, const InputVector& u, int span, bool clamped) const {
  StateVector zn = z;
  for (int j = 0; j < span; ++j) zn = clamped ? StepClamped(zn, u) : Step(zn, u, opt.dt_s, opt.geometry.wheelbase_m);
  return zn;
}

double Planner::Impl::EvaluateTry(double* violation, double* cost) {
  ++evaluations;
  Rollout(u_try, &z_try, &u_try);
  const double merit = BuildModel(z_try, u_try, &qp_try, violation, cost);
  worst_tag_try = build_tag;
  return merit;
}

void Planner::Impl::AcceptTry(double violation) {
  max_violation = violation;
  worst_tag = worst_tag_try;
  std::swap(z, z_try);
  std::swap(u, u_try);
  std::swap(qp, qp_try);
  std::swap(row_tags, row_tags_try);
}

// The speed reference of a start slower than v_des: a from a_0 towards
// min(speed_up_acceleration, sqrt(2 J (v_des - v))) at |da/dt| <= J = speed_up_jerk, so that
// it reaches v_des with a = 0 (the speed still gained while a falls to 0 at J is a^2 / 2J).
// Time-consistent: a cycle continues the previous cycle's profile, shifted by the replanning
// period, while the ego is within kSpeedUpResetMps of it (re-anchored at the ego's speed and
// max(a_0, 0) every cycle, the QP's lag behind the reference compounded and the ego crept).
void Planner::Impl::PrepareSpeedUp() {
  constexpr double kSpeedUpResetMps = 0.5;
  const double J = opt.speed_up_jerk, a_max = opt.speed_up_acceleration, dt = opt.dt_s;
  std::vector<double> previous_v = std::move(speed_up), previous_a = std::move(speed_up_accel);
  speed_up.clear();
  speed_up_accel.clear();
  if (!(J > 0 && a_max > 0) || z_init[kV] >= v_des) return;
  double v = z_init[kV], a = std::max(0.0, z_init[kA]);
  const size_t shift = static_cast<size_t>(std::lround(opt.replan_period_s / dt));
  if (has_previous && shift < previous_v.size() && std::abs(speed_up_v_des - v_des) < 1e-9 &&
      std::abs(previous_v[shift] - v) < kSpeedUpResetMps) {
    v = previous_v[shift];
    a = previous_a[shift];
  }
  speed_up_v_des = v_des;
  speed_up.resize(static_cast<size_t>(N) + 1);
  speed_up_accel.resize(speed_up.size());
  for (size_t k = 0; k < speed_up.size(); ++k) {
    speed_up[k] = v;
    speed_up_accel[k] = a;
    const double target = std::min(a_max, std::sqrt(2.0 * J * std::max(0.0, v_des - v)));
    const double a_next = std::clamp(target, a - J * dt, a + J * dt);
    v = std::clamp(v + 0.5 * (a + a_next) * dt, 0.0, v_des);
    a = v >= v_des ? 0.0 : a_next;
  }
}

// An ego that starts outside the tightened corridor (a closed-loop ego drifted, or a narrow
// lane), or pointing out of it (a logged pose at an angle to the route), cannot be inside it
// 0.1 s later: each side's initial excess over the lane boundary plus the node's back-off,
// plus the outward excursion of straightening a heading error d at curvature kappa
// (d^2 / (2 kappa), over d / kappa metres), is allowed, then shrinks with the distance
// travelled, so the rows ask for a recovery, not the impossible. kappa is half the
// curvature limit, and no more than the curve speed cap's lateral acceleration allows at the
// ego's speed (at 20 m/s a heading error of 10 deg swings 2.4 m out, not the 0.17 m of half
// the curvature limit: a logged pose at a ramp's end was infeasible, cycle after cycle,
// until the ego had braked to a stop). BuildModel adds the node's back-off, not the start's:
// it grows with the ego's predicted sigma up to back_off_hold_s, and a slow ego cannot move
// sideways by that growth (a creeping ego near the lane edge was infeasible from 1 s on).
// Depends on the start only: once per cycle (Setup), not per iterate.
void Planner::Impl::PrepareCorridorStart() {
  CorridorStart& cs = corridor_start;
  cs = CorridorStart{};
  const double v0 = std::max(z_init[kV], 1.0);
  const double kappa = std::min(0.5 * opt.limits.max_curvature, kSwingLateralAccel / (v0 * v0));
  int hint0 = 0;
  const double dpsi = WrapAngle(z_init[kPsi] - ref.ProjectNearest({z_init[kX], z_init[kY]}, &hint0).heading);
  CorridorStart::Side& towards = cs.side[dpsi > 0 ? 0 : 1];  // the side the heading points to
  if (dpsi != 0.0) {
    towards.swing = dpsi * dpsi / (2 * kappa);
    towards.s_swing = std::abs(dpsi) / kappa;
  }
  const Pose2 pose0{{z_init[kX], z_init[kY]}, z_init[kPsi]};
  for (int j = 0; j < 4; ++j) {
    const Vec2 o = ego_corners[j];
    int hint = 0;
    const ReferencePath::Point pc = ref.ProjectNearest(pose0.ToParent(o), &hint);
    if (j == 0) cs.s_start = pc.s;
    if (o.y > 0) cs.side[0].excess = std::max(cs.side[0].excess, pc.lateral - pc.left);
    else cs.side[1].excess = std::max(cs.side[1].excess, -pc.lateral - pc.right);
  }
}

double Planner::Impl::BuildModel(const std::vector<StateVector>& zb, const std::vector<InputVector>& ub,
                                 TreeQp* m, double* max_viol, double* cost_out) {
  const PlannerWeights& W = opt.weights;
  const VehicleLimits& L = opt.limits;
  const double rho = W.constraint_penalty;
  double cost = 0.0, penalty = 0.0, worst = 0.0;
  build_tag = RowTag{};
  row_tags_try.clear();  // BuildModel fills qp_try only (EvaluateTry)
  m->z0 = z_init;
  // The corridor's allowance for a start outside it or pointing out of it (PrepareCorridorStart).
  const CorridorStart& cs0 = corridor_start;
  trig.resize(nodes.size());
  for (size_t i = 0; i < nodes.size(); ++i) {
    TreeQpNode& q = m->nodes[i];
    const Node& node = nodes[i];
    const StateVector& zi = zb[i];
    trig[i] = StateTrig::Of(zi);  // the node's corners and box, its children's linearisation
    q.parent = node.parent;
    q.Q.setZero();
    q.q.setZero();
    q.soft.clear();
    // Steering within the lateral-acceleration bound at the iterate's speed (reachable from
    // its parent's steering; node 0 is the fixed start).
    const double steer_i =
        i == 0 ? steer_max
               : SteeringBoundAt(steer_max, L, opt.geometry, zi[kV], zb[node.parent][kDelta], node.span * opt.dt_s);
    q.z_lower << -kInf, -kInf, -kInf, -kInf, -L.max_deceleration, -steer_i;
    q.z_upper << kInf, kInf, kInf, kInf, L.max_acceleration, steer_i;
    q.u_lower << -L.max_jerk, -L.max_steering_rate;
    q.u_upper << L.max_jerk, L.max_steering_rate;
    // Cost weights integrate over time: the input's over its children's interval, the
    // node's stage terms (below) over its own.
    double w = node.weight * child_span[i];
    if (has_children[i]) {
      q.R.setZero();
      q.R(0, 0) = 2 * w * jerk_weight;
      q.R(1, 1) = 2 * w * W.steering_rate;
      q.r.setZero();
      cost += w * (jerk_weight * ub[i][0] * ub[i][0] + W.steering_rate * ub[i][1] * ub[i][1]);
      // Jerk beyond comfortable_jerk costs weights.excess_jerk (|j| - j_c)^2 (one-sided,
      // taken where the iterate is beyond it, as the comfort term below).
      const double excess = W.excess_jerk > 0 ? std::abs(ub[i][0]) - opt.comfortable_jerk : 0.0;
      if (excess > 0) {
        const double sign = ub[i][0] > 0 ? 1.0 : -1.0;
        cost += w * W.excess_jerk * excess * excess;
        q.R(0, 0) += 2 * w * W.excess_jerk;
        q.r(0) -= 2 * w * W.excess_jerk * opt.comfortable_jerk * sign;
      }
    } else {
      q.R.setIdentity();
      q.r.setZero();
    }
    if (i == 0) continue;
    w = node.weight * node.span;
    // Dynamics linearised at the parent's iterate; zb[i] = f(zb[p], ub[p]) (node.span steps
    // with the input held: the steps' Jacobians composed).
    const int p = node.parent;
    Linearize(zb[p], ub[p], opt.dt_s, opt.geometry.wheelbase_m, trig[p], &q.A, &q.B);
    if (node.span > 1) {
      StateVector zs = Step(zb[p], ub[p], opt.dt_s, opt.geometry.wheelbase_m, trig[p]);
      StateMatrix As;
      ControlMatrix Bs;
      for (int j = 1; j < node.span; ++j) {
        Linearize(zs, ub[p], opt.dt_s, opt.geometry.wheelbase_m, &As, &Bs);
        q.B = (As * q.B + Bs).eval();
        q.A = (As * q.A).eval();
        zs = Step(zs, ub[p], opt.dt_s, opt.geometry.wheelbase_m);
      }
    }
    q.c = zi - q.A * zb[p] - q.B * ub[p];
    // Cost.
    // The node lies at or beyond its parent along the path (v >= 0): its local search
    // starts no earlier than the parent's segment.
    hints[i] = std::max(hints[i], hints[p]);
    const ReferencePath::Point pr = ref.Project({zi[kX], zi[kY]}, &hints[i]);
    // The speed and acceleration the cost tracks (Reference: desired speed, ramp, speed-up
    // profile, curve cap, braking onset).
    const SpeedTarget target = Reference(pr.s, node.step, node.branch);
    const double v_ref = target.v, a_ref = target.a;
    const double dv = zi[kV] - v_ref, da = zi[kA] - a_ref;
    const double dpsi = WrapAngle(zi[kPsi] - pr.heading);
    // The lateral target: the lane reference, or the nudge past standing agents
    // (nudge_reference; 0 where none).
    const double d_ref = NudgeOffsetAt(pr.s), lat = pr.lateral - d_ref;
    cost += w * (W.speed * dv * dv + W.lateral * lat * lat +
                 W.heading * dpsi * dpsi + W.acceleration * da * da +
                 W.steering * zi[kDelta] * zi[kDelta]);
    q.Q(kV, kV) += 2 * w * W.speed;
    q.q(kV) -= 2 * w * W.speed * v_ref;
    const Eigen::Vector2d n(pr.normal.x, pr.normal.y);
    q.Q.block<2, 2>(kX, kX) += 2 * w * W.lateral * n * n.transpose();
    q.q.segment<2>(kX) -= 2 * w * W.lateral * (pr.normal.x * pr.point.x + pr.normal.y * pr.point.y + d_ref) * n;
    q.Q(kPsi, kPsi) += 2 * w * W.heading;
    q.q(kPsi) -= 2 * w * W.heading * (zi[kPsi] - dpsi);
    q.Q(kA, kA) += 2 * w * W.acceleration;
    q.q(kA) -= 2 * w * W.acceleration * a_ref;
    q.Q(kDelta, kDelta) += 2 * w * W.steering;
    // Tracking of the nominal's path (the ego's own forecast): its lateral offset, where
    // the node projects inside the path.
    if (W.nominal > 0 && nominal_path_of[i] >= 0) {
      const ReferencePath& path = nominal_paths[nominal_path_of[i]];
      const ReferencePath::Point pn = path.Project({zi[kX], zi[kY]}, &nominal_hint[i]);
      if (pn.s > 0.0 && pn.s < path.length()) {
        cost += w * W.nominal * pn.lateral * pn.lateral;
        const Eigen::Vector2d ne(pn.normal.x, pn.normal.y);
        q.Q.block<2, 2>(kX, kX) += 2 * w * W.nominal * ne * ne.transpose();
        q.q.segment<2>(kX) -= 2 * w * W.nominal * Dot(pn.normal, pn.point) * ne;
      }
    }
    // Soft rows; each adds its violation at the iterate to the merit.
    // The merit counts every violation; acceptance (max_violation) counts a row's violation
    // only beyond its `tolerated` part (0 but for the corridor rows, below).
    auto note = [&](double viol, RowKind kind, int agent, int mode, double tolerated = 0.0) {
      penalty += rho * viol;
      viol = std::max(0.0, viol - tolerated);
      if (viol > worst) {
        worst = viol;
        build_tag = {kind, agent, mode, node.step};
      }
    };
    auto add_row = [&](const StateRow& g, double h, RowKind kind, int agent = -1, int mode = -1,
                       double tolerated = 0.0) {
      q.soft.push_back({g, h, rho});
      row_tags_try.push_back({kind, agent, mode, node.step});
      note(std::max(0.0, g.dot(zi) - h), kind, agent, mode, tolerated);
    };
    // Speed 0 <= v <= max_speed: rows only within kSpeedRowBand of a bound (a single SQP
    // step does not move the speed of a node that far); the merit counts every violation.
    StateRow g = StateRow::Zero();
    if (zi[kV] > L.max_speed_mps - kSpeedRowBand) {
      g(kV) = 1.0;
      add_row(g, L.max_speed_mps, RowKind::kSpeed);
    } else {
      note(std::max(0.0, zi[kV] - L.max_speed_mps), RowKind::kSpeed, -1, -1);
    }
    if (zi[kV] < kSpeedRowBand) {
      g(kV) = -1.0;
      add_row(g, 0.0, RowKind::kSpeed);
    } else {
      note(std::max(0.0, -zi[kV]), RowKind::kSpeed, -1, -1);
    }
    // Comfort: braking beyond comfort_deceleration costs weights.comfort (a - a_c)^2 (a
    // one-sided quadratic, taken where the iterate is beyond it; a preference, never a
    // constraint, so it never makes a cycle fall back).
    if (opt.comfort_deceleration > 0 && W.comfort > 0 && zi[kA] < -opt.comfort_deceleration) {
      const double e = zi[kA] + opt.comfort_deceleration;
      cost += w * W.comfort * e * e;
      q.Q(kA, kA) += 2 * w * W.comfort;
      q.q(kA) += 2 * w * W.comfort * opt.comfort_deceleration;
    }
    // Ego corners c_j = (x, y) + R(psi) o_j of the ego state zp, linearised in the node's
    // state through J = d zp / d zi: c_j ~ (gx_j, gy_j) zi + p0_j. For the node itself zp = zi
    // and J = I (the rows in x, y and psi only).
    struct Corners {
      std::array<Vec2, 4> c, p0;
      std::array<StateRow, 4> gx, gy;
    };
    auto corners = [&](const StateVector& zp, Vec2 forward, const Eigen::Matrix<double, kNx, kNx>& J) {
      Corners k;
      const double cs = forward.x, sn = forward.y;  // cos and sin of zp's heading
      const Pose2 pose{{zp[kX], zp[kY]}, zp[kPsi]};
      for (int j = 0; j < 4; ++j) {
        const Vec2 o = ego_corners[j];
        k.c[j] = pose.ToParent(o);
        const Vec2 d{-sn * o.x - cs * o.y, cs * o.x - sn * o.y};  // d c_j / d psi
        k.gx[j] = J.row(kX) + d.x * J.row(kPsi);
        k.gy[j] = J.row(kY) + d.y * J.row(kPsi);
        k.p0[j] = {k.c[j].x - k.gx[j].dot(zi), k.c[j].y - k.gy[j].dot(zi)};
      }
      return k;
    };
    const Vec2 node_forward{trig[i].cos_psi, trig[i].sin_psi};
    const Corners node_corners = corners(zi, node_forward, Eigen::Matrix<double, kNx, kNx>::Identity());
    const std::array<Vec2, 4>& ec = node_corners.c;
    const std::array<StateRow, 4>& gx = node_corners.gx;
    const std::array<StateRow, 4>& gy = node_corners.gy;
    // Corridor: the left corners' lateral offset e(z) = n'(c(z) - p_ref) <= left - back-off,
    // the right corners' >= -(right - back-off).
    for (int j = 0; j < 4; ++j) {
      int hint = hints[i];
      const ReferencePath::Point pc = ref.Project(ec[j], &hint);
      const double back_off = opt.corridor_margin_m + opt.risk_beta * EgoLateralStd(static_cast<int>(i), pc.normal);
      // Acceptance tolerates the margin (a preference) on the root (t <= T_b: what is driven
      // before the next replans; the lane boundary less the ego's predicted back-off is the
      // limit) and the whole back-off after T_b (a contingency 1-5 s ahead is replanned
      // before it is driven: the lane boundary itself is the limit there, the back-off
      // shapes the optimum through the merit; docs/DEPARTURES.md).
      const double tolerated = node.step > nb ? back_off : opt.corridor_margin_m;
      const StateRow gl = pc.normal.x * gx[j] + pc.normal.y * gy[j];
      const double e0 = pc.lateral - gl.dot(zi);
      const double ds = std::max(0.0, pc.s - cs0.s_start);
      if (ego_corners[j].y > 0)
        add_row(gl, pc.left - back_off - e0 + cs0.side[0].Allowed(back_off, ds), RowKind::kCorridor, -1, -1, tolerated);
      else
        add_row(-gl, pc.right - back_off + e0 + cs0.side[1].Allowed(back_off, ds), RowKind::kCorridor, -1, -1, tolerated);
    }
    // Separating hyperplanes between the ego's box and each agent's box, per group of modes.
    // The normal A points from the agent's closest point to the ego's at the iterate; the
    // row for ego corner j: A c_j(z) >= max_i A corner_i + clearance + back-off. On a node
    // safe against several modes (the root), a mode whose normal is within ~8 deg of an
    // earlier row's joins that row (its bound becomes the larger of the two). `zp` is the
    // ego's state at `step` (the node's own, or a step inside its interval), cn its corners.
    bool hold_stand = false;  // hold_excused_stand: a row keeps this node standing
    auto collision_rows = [&](const StateVector& zp, Vec2 forward, int step, const Corners& cn, double activation_m,
                              bool moving_only) {
      const Vec2 centre{zp[kX], zp[kY]};
      const BoxFrame ego_box = EgoFrame(centre, zp[kPsi], forward);
      // hold_excused_stand, on the node's own state (the rows between nodes add no speed row).
      const bool standing = opt.hold_excused_stand && !moving_only && zp[kV] < opt.responsibility.stopped_speed_mps;
      for (int a = 0; a < M; ++a) {
        if (!relevant[a]) continue;
        plane_buffer.clear();
        for (int k : ModesOf(static_cast<int>(i))) {
          const AgentBox& ab = Agent(a, k, step);
          if (moving_only && ab.speed < opt.responsibility.moving_speed_mps) continue;
          if (Distance(centre, ab.box.center) - ego_reach - ab.reach - ab.clearance > activation_m)
            continue;
          if (!Responsible(zp, ego_box.axes[0], ab, step)) {
            // Excused only because it stands: moving, it would have to keep clear of ab.
            if (standing && !hold_stand && !ab.yields) {
              StateVector zm = zp;
              zm[kV] = opt.responsibility.stopped_speed_mps;
              if (Responsible(zm, ego_box.axes[0], ab, step) &&
                  SeparateBoxes(ego_box, ab.frame).distance < ab.clearance + opt.max_back_off_m)
                hold_stand = true;
            }
            continue;
          }
          const BoxSeparation sep = SeparateBoxes(ego_box, ab.frame);
          if (sep.distance - ab.clearance > activation_m) continue;
          const Vec2 A = sep.normal;
          auto bound = [&](Vec2 nn) {
            const double var = nn.x * nn.x * ab.cov_xx + 2 * nn.x * nn.y * ab.cov_xy + nn.y * nn.y * ab.cov_yy;
            double mx = -kInf;
            for (const Vec2& c : ab.frame.corners) mx = std::max(mx, Dot(nn, c));
            return mx + ab.clearance +
                   std::min(opt.risk_beta * std::sqrt(std::max(var, 0.0)), opt.max_back_off_m);
          };
          bool merged = false;
          for (Plane& pl : plane_buffer)
            if (Dot(pl.normal, A) > kMergeCosine) {
              const double b = bound(pl.normal);
              if (b > pl.bound) pl.bound = b, pl.mode = k;
              merged = true;
              break;
            }
          if (!merged) plane_buffer.push_back({A, bound(A), k});
        }
        // A (G_j z + p0_j) >= bound  <=>  -(A G_j) z <= A p0_j - bound, for the corners on
        // the agent's side (within 1 m of the nearest along A).
        for (const Plane& pl : plane_buffer) {
          double lo = kInf;
          for (int j = 0; j < 4; ++j) lo = std::min(lo, Dot(pl.normal, cn.c[j]));
          for (int j = 0; j < 4; ++j)
            if (Dot(pl.normal, cn.c[j]) <= lo + 1.0)
              add_row(-(pl.normal.x * cn.gx[j] + pl.normal.y * cn.gy[j]), Dot(pl.normal, cn.p0[j]) - pl.bound,
                      RowKind::kCollision, a, pl.mode);
        }
      }
    };
    collision_rows(zi, node_forward, node.step, node_corners, opt.activation_distance_m, false);
    if (hold_stand) {
      StateRow gv = StateRow::Zero();
      gv(kV) = 1.0;
      add_row(gv, 0.9 * opt.responsibility.stopped_speed_mps, RowKind::kSpeed);
    }
    // A node more than one step from its parent (branch_step): rows at the steps between
    // too, on the node's own state, for the moving agents closer than kBetweenActivationM
    // there (the node's rows shape the plan; these keep the gaps between nodes closed). A
    // standing agent gets none: passing it, the smallest gap lies along the stretch where
    // the boxes overlap lengthwise (their lengths summed, >= 5 m), which nodes 0.2 s apart
    // sample up to 25 m/s; the independent check reads every step either way. The ego there
    // is the node stepped back (BackStep), linearised by finite differences.
    for (int back = node.span - 1; back >= 1; --back) {
      const StateVector zm = BackStep(zi, back);
      Eigen::Matrix<double, kNx, kNx> J;
      for (int c = 0; c < kNx; ++c) {
        StateVector zc = zi;
        const double eps = 1e-6 * std::max(1.0, std::abs(zi[c]));
        zc[c] += eps;
        J.col(c) = (BackStep(zc, back) - zm) / eps;
      }
      const Vec2 forward{std::cos(zm[kPsi]), std::sin(zm[kPsi])};
      collision_rows(zm, forward, node.step - back, corners(zm, forward, J), kBetweenActivationM, true);
    }
  }
  *max_viol = worst;
  *cost_out = cost;
  return cost + penalty;
}

}  // namespace cogdrive::planner
