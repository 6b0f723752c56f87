#include "cogdrive/model/loss.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace cogdrive::model {

bool LossOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* msg) {
    if (why) *why = msg;
    return false;
  };
  if (!(cls_weight() >= 0)) return fail("cls_weight: expected >= 0");
  if (!(mode_weight() >= 0)) return fail("mode_weight: expected >= 0");
  if (!(margin() >= 0)) return fail("margin: expected >= 0");
  if (!(cls_ce_weight() >= 0)) return fail("cls_ce_weight: expected >= 0");
  if (!(nll_weight() >= 0)) return fail("nll_weight: expected >= 0");
  if (!(yaw_weight() >= 0)) return fail("yaw_weight: expected >= 0");
  if (nll() != "laplace" && nll() != "gaussian" && nll() != "gaussian_correlated")
    return fail("nll: expected \"laplace\", \"gaussian\" or \"gaussian_correlated\"");
  if (cls_hinge() != "probability" && cls_hinge() != "logit")
    return fail("cls_hinge: expected \"probability\" or \"logit\"");
  if (!(mode_threshold_rad() >= 0)) return fail("mode_threshold_rad: expected >= 0");
  if (!(mode_temperature_rad() > 0)) return fail("mode_temperature_rad: expected > 0");
  if (!(position_scale_m() > 0)) return fail("position_scale_m: expected > 0");
  if (!(focal_weight() >= 0)) return fail("focal_weight: expected >= 0");
  if (others_winner() != "joint" && others_winner() != "own")
    return fail("others_winner: expected \"joint\" or \"own\"");
  if (!(agent_cls_weight() >= 0)) return fail("agent_cls_weight: expected >= 0");
  if (!(winner_others_weight() >= 0 || winner_others_weight() == -1.0))
    return fail("winner_others_weight: expected >= 0, or -1 (winner by the joint FDE over all agents)");
  return true;
}

namespace {

// Selects each agent's mode `winner` [B, A] of x [B, A, K, ...] -> [B, A, ...].
torch::Tensor SelectMode(const torch::Tensor& x, const torch::Tensor& winner) {
  std::vector<int64_t> shape(x.sizes().begin(), x.sizes().end());
  std::vector<int64_t> view(shape.size(), 1);
  view[0] = shape[0];
  view[1] = shape[1];
  auto idx = winner.reshape(view);
  shape[2] = 1;
  return x.gather(2, idx.expand(shape)).squeeze(2);
}

}  // namespace

torch::Tensor SoftInteractionModes(const torch::Tensor& focal, const torch::Tensor& neighbor,
                                   const torch::Tensor& side, double threshold, double tau) {
  auto u = neighbor - focal;                          // [B, M, T+1, 2]
  auto u0 = u.narrow(2, 0, u.size(2) - 1), u1 = u.narrow(2, 1, u.size(2) - 1);
  auto cross = u0.select(-1, 0) * u1.select(-1, 1) - u0.select(-1, 1) * u1.select(-1, 0);
  auto dot = (u0 * u1).sum(-1);
  // wrap(beta_{t+1} - beta_t); the tiny offset keeps atan2's gradient finite at u = 0.
  auto dtheta = torch::atan2(cross, dot + 1e-6).sum(-1);  // [B, M]
  auto s = side * dtheta;
  auto p_pos = torch::sigmoid((s - threshold) / tau);
  auto p_neg = torch::sigmoid((-s - threshold) / tau);
  auto p_zero = (1.0 - p_pos - p_neg).clamp_min(0.0);
  return torch::stack({p_neg, p_zero, p_pos}, -1);  // [B, M, 3]
}

LossNormalizers CountNormalizers(const Batch& batch) {
  torch::NoGradGuard no_grad;
  auto valid = batch.future_valid.logical_and(batch.agent_mask.unsqueeze(-1)).to(torch::kDouble);  // [B, A, T]
  LossNormalizers n;
  n.steps = valid.sum().item<double>();
  n.focal_steps = valid.select(1, 0).sum().item<double>();
  n.scenes = valid.sum({1, 2}).gt(0).sum().item<double>();
  n.neighbours = batch.neighbor_index.size(1) > 0 ? batch.neighbor_mask.to(torch::kDouble).sum().item<double>() : 0.0;
  n.others = valid.any(-1).narrow(1, 1, valid.size(1) - 1).sum().item<double>();
  return n;
}

LossTerms ComputeLoss(const NetOutput& out, const Batch& batch, const LossOptions& opt,
                      const LossNormalizers* global) {
  const LossNormalizers norm = global ? *global : CountNormalizers(batch);
  const auto& pos = out.positions;  // [B, A, K, T, 2]
  const int64_t B = pos.size(0), A = pos.size(1), K = pos.size(2), T = pos.size(3);
  const auto fopt = pos.options();
  auto gt = batch.future.narrow(-1, 0, 2);                              // [B, A, T, 2]
  auto gt_yaw = batch.future.select(-1, 2);                             // [B, A, T]
  auto valid = batch.future_valid.logical_and(batch.agent_mask.unsqueeze(-1));  // [B, A, T]
  auto vf = valid.to(fopt.dtype());
  auto agent_w = valid.any(-1).to(fopt.dtype());                        // [B, A]
  auto scene_w = agent_w.sum(1).gt(0).to(fopt.dtype());                 // [B]
  // Agent 0 is the focal (centre) agent. [1, A]
  auto is_focal = torch::zeros({1, A}, fopt);
  is_focal.select(1, 0).fill_(1.0);
  auto focal_w = agent_w * is_focal;                                    // [B, A]
  auto others_w = agent_w - focal_w;                                    // [B, A]

  // Last valid future step of each agent. [B, A]
  auto steps = torch::arange(1, T + 1, fopt).view({1, 1, T});
  auto last = (vf * steps).argmax(-1);
  auto pred_final = pos.gather(3, last.view({B, A, 1, 1, 1}).expand({B, A, K, 1, 2})).squeeze(3);
  auto gt_final = gt.gather(2, last.view({B, A, 1, 1}).expand({B, A, 1, 2}));  // [B, A, 1, 2]
  auto fde = (pred_final - gt_final).norm(2, -1);                        // [B, A, K]
  auto joint_fde = (fde * agent_w.unsqueeze(-1)).sum(1) / agent_w.sum(1, true).clamp_min(1.0);  // [B, K]
  auto focal_fde = (fde * focal_w.unsqueeze(-1)).sum(1);                 // [B, K] (0 without focal future)
  auto others_fde = (fde * others_w.unsqueeze(-1)).sum(1) / others_w.sum(1, true).clamp_min(1.0);  // [B, K]
  LossTerms terms;
  auto selection = opt.winner_others_weight() < 0 ? joint_fde
                                                   : focal_fde + opt.winner_others_weight() * others_fde;
  terms.winner = std::get<1>(selection.detach().min(1));                // [B]
  const auto own_best = std::get<1>(fde.detach().min(2));               // [B, A]
  terms.agent_winner = terms.winner.view({B, 1}).expand({B, A});
  if (opt.others_winner() == "own")
    terms.agent_winner = torch::where(is_focal.gt(0.5).expand({B, A}), terms.agent_winner, own_best);

  auto pw = SelectMode(pos, terms.agent_winner);                        // [B, A, T, 2]
  auto bw = SelectMode(out.scales, terms.agent_winner);                 // [B, A, T, 2]
  auto yw = SelectMode(out.yaw, terms.agent_winner);                    // [B, A, T]
  auto err = pw - gt;
  // Per agent-step terms [B, A, T], averaged over the steps selected by `w` [B, A, T].
  auto mse_t = (err / opt.position_scale_m()).pow(2).sum(-1) * 0.5;
  // Laplace, per axis: ln 2b + |e| / b. The Gaussians: the bivariate NLL
  // ln(2 pi sx sy sqrt(1 - rho^2)) + (zx^2 + zy^2 - 2 rho zx zy) / (2 (1 - rho^2)), z = e / sigma,
  // rho from the correlation head ("gaussian_correlated") or 0 ("gaussian": the sum of the
  // two axes' ln sigma + z^2 / 2 + ln sqrt(2 pi)). Halved: per axis.
  torch::Tensor nll_t;
  if (opt.nll() == "laplace") {
    nll_t = ((2.0 * bw).log() + err.abs() / bw).sum(-1) * 0.5;
  } else {
    const bool correlated = opt.nll() == "gaussian_correlated";
    if (correlated && !out.correlation.defined())
      throw std::invalid_argument("loss.nll \"gaussian_correlated\": the network has no correlation head");
    auto z = err / bw;
    auto zx = z.select(-1, 0), zy = z.select(-1, 1);
    auto quad = zx * zx + zy * zy;
    auto log_det = bw.log().sum(-1);
    if (correlated) {
      auto rho = SelectMode(out.correlation, terms.agent_winner);  // [B, A, T]
      auto om = 1.0 - rho * rho;
      log_det = log_det + 0.5 * om.log();
      quad = (quad - 2.0 * rho * zx * zy) / om;
    }
    nll_t = (log_det + 0.5 * quad + 2.0 * 0.9189385332046727) * 0.5;
  }
  auto yaw_t = (1.0 - torch::cos(yw - gt_yaw)) * 0.5;
  auto mean_over = [](const torch::Tensor& x, const torch::Tensor& w, double count) {
    return (x * w).sum() / std::max(count, 1.0);
  };
  auto vf_focal = vf * is_focal.unsqueeze(-1);
  const double fw = opt.focal_weight();
  terms.mse = mean_over(mse_t, vf, norm.steps) + fw * mean_over(mse_t, vf_focal, norm.focal_steps);
  terms.nll = mean_over(nll_t, vf, norm.steps) + fw * mean_over(nll_t, vf_focal, norm.focal_steps);
  terms.yaw = mean_over(yaw_t, vf, norm.steps) + fw * mean_over(yaw_t, vf_focal, norm.focal_steps);
  terms.reg = terms.mse + opt.nll_weight() * terms.nll + opt.yaw_weight() * terms.yaw;
  const auto count = vf.sum().clamp_min(1.0);

  // Max-margin on the joint-mode probabilities (the paper's), or on the logits (first design).
  const auto num_scenes = scene_w.sum().clamp_min(1.0);
  if (K > 1) {
    const auto scores = opt.cls_hinge() == "logit" ? out.mode_logits : torch::softmax(out.mode_logits, 1);
    auto s_star = scores.gather(1, terms.winner.view({B, 1}));  // [B, 1]
    auto hinge = torch::relu(opt.margin() + scores - s_star);
    auto not_winner = torch::ones({B, K}, fopt).scatter(1, terms.winner.view({B, 1}), 0.0);
    auto per_scene = (hinge * not_winner).sum(1) / static_cast<double>(K - 1);  // [B]
    if (opt.cls_ce_weight() > 0)
      per_scene = per_scene - opt.cls_ce_weight() *
                                  torch::log_softmax(out.mode_logits, 1).gather(1, terms.winner.view({B, 1})).squeeze(1);
    terms.cls = (per_scene * scene_w).sum() / std::max(norm.scenes, 1.0);
    if (out.agent_logits.defined() && opt.agent_cls_weight() > 0) {
      auto logp = torch::log_softmax(out.agent_logits, -1).gather(2, own_best.unsqueeze(-1)).squeeze(-1);  // [B, A]
      terms.cls = terms.cls - opt.agent_cls_weight() * (logp * others_w).sum() / std::max(norm.others, 1.0);
    }
  } else {
    terms.cls = torch::zeros({}, fopt);
  }

  // Interaction-mode surrogate on the winner's futures, in the centre (focal) agent's frame.
  const int64_t M = batch.neighbor_index.size(1);
  if (M > 0) {
    auto pose = batch.agent_pose.gather(1, batch.neighbor_index.unsqueeze(-1).expand({B, M, 3}));  // [B, M, 3]
    auto traj = pw.gather(1, batch.neighbor_index.view({B, M, 1, 1}).expand({B, M, T, 2}));  // [B, M, T, 2]
    auto c = pose.select(-1, 2).cos().unsqueeze(-1), s = pose.select(-1, 2).sin().unsqueeze(-1);
    auto tx = pose.select(-1, 0).unsqueeze(-1), ty = pose.select(-1, 1).unsqueeze(-1);
    auto nx = c * traj.select(-1, 0) - s * traj.select(-1, 1) + tx;  // [B, M, T]
    auto ny = s * traj.select(-1, 0) + c * traj.select(-1, 1) + ty;
    auto neighbor = torch::cat({torch::stack({tx, ty}, -1), torch::stack({nx, ny}, -1)}, 2);  // [B, M, T+1, 2]
    auto focal_traj = torch::cat({torch::zeros({B, 1, 2}, fopt), pw.select(1, 0)}, 1);  // [B, T+1, 2]
    auto focal = focal_traj.unsqueeze(1).expand({B, M, T + 1, 2});
    auto probs = SoftInteractionModes(focal, neighbor, batch.neighbor_side,
                                      opt.mode_threshold_rad(), opt.mode_temperature_rad());
    auto p_label = probs.gather(-1, (batch.neighbor_mode + 1).unsqueeze(-1)).squeeze(-1);  // [B, M]
    auto nm = batch.neighbor_mask.to(fopt.dtype());
    terms.mode = (-(p_label.clamp_min(1e-6)).log() * nm).sum() / std::max(norm.neighbours, 1.0);
  } else {
    terms.mode = torch::zeros({}, fopt);
  }
  terms.total = terms.reg + opt.cls_weight() * terms.cls + opt.mode_weight() * terms.mode;

  torch::NoGradGuard no_grad;
  terms.min_ade = (err.norm(2, -1) * vf).sum() / count;
  terms.min_fde = (joint_fde.gather(1, terms.winner.view({B, 1})).squeeze(1) * scene_w).sum() / num_scenes;
  // The evaluation's number: the focal's own best mode (minFDE_K), over scenes with a focal future.
  auto has_focal = focal_w.select(1, 0);                                // [B]
  terms.focal_min_fde = (std::get<0>(focal_fde.min(1)) * has_focal).sum() / has_focal.sum().clamp_min(1.0);
  return terms;
}

}  // namespace cogdrive::model
