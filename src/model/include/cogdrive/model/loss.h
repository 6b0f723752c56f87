// cogdrive/model/loss.h — the training objective L = Lreg + w_cls Lcls + w_mode Lmode.
//
// Winner (winner-takes-all on a JOINT mode: mode k of every agent is one joint future, and
// the same k* is trained for every agent of the scene). Focal-centred by default:
//   k* = argmin_k [ FDE_focal,k + winner_others_weight * mean_{a != focal} FDE_a,k ],
// each agent's FDE at its last valid future step; the focal is agent 0 (the scene's centre).
// Why: the evaluation scores the focal's best of K modes, and a scene holds up to 32-64
// agents, most of them easy (parked, queued, straight). With the winner chosen by the joint
// FDE over all agents (winner_others_weight = -1, the first design) the focal's error barely
// moves k*, the focal's K modes were never pulled apart, and held-out focal minFDE_6 stayed
// near constant velocity (docs/MODEL.md). The small others' term breaks ties between modes
// with similar focal endpoints in favour of the one whose other agents fit too.
//
// Lreg  = R(all valid agent-steps) + focal_weight * R(the focal's valid steps), each
//         R = position MSE of the winner (in units of position_scale_m, averaged over valid
//         steps and both axes) + nll_weight * Laplace NLL of the winner's (mean, scale)
//         + yaw_weight * (1 - cos(yaw_pred - yaw_gt)) / 2. Each R is a mean over its own
//         steps, so the focal's term does not shrink as the scene grows.
// Lcls  = max-margin on the joint-mode probabilities p = softmax(s) (the paper's): mean over
//         k != k* of max(0, margin + p_k - p_k*), margin epsilon = 0.2
//         + cls_ce_weight * cross-entropy -log p_k* (a proper score: it calibrates p).
//         cls_hinge = "logit" puts the hinge on the logits s instead (the first design; that
//         hinge is satisfied by logit gaps of epsilon, i.e. p* ~ 0.2 with K = 6: issue 14).
//         With per-agent scores (model.agent_scores) Lcls also holds
//         agent_cls_weight * mean over non-focal agents a of -log p_a(k*_a), k*_a the agent's
//         own best mode by FDE: marginal probabilities for each agent's own modes.
// Lmode = interaction-mode surrogate (below), weight 0.01.
//
// The Lmode surrogate. The label function (core/interaction_mode.h) is
//   mode = sign(side * dtheta) when |side * dtheta| > threshold, else 0,
//   dtheta = sum_t wrap(beta_{t+1} - beta_t), beta_t the world bearing focal -> neighbour,
// a step function of the trajectories: its gradient is zero almost everywhere. We make both
// pieces smooth:
//   1. wrap(beta_{t+1} - beta_t) = atan2(cross(u_t, u_{t+1}), dot(u_t, u_{t+1})) with
//      u_t = p_neighbour(t) - p_focal(t): exactly the wrapped bearing change, differentiable
//      wherever the agents do not coincide; u_0 is the known current offset, so the step from
//      the last observed state into the future counts, as in the label.
//   2. the three-way threshold becomes two sigmoids of temperature tau:
//        P(+1) = sigmoid((s - threshold) / tau), P(-1) = sigmoid((-s - threshold) / tau),
//        P(0) = 1 - P(+1) - P(-1),   s = side * dtheta on the winner's predicted futures.
//      Since the two sigmoid arguments sum to -2 threshold / tau <= 0, P(+1) + P(-1) <= 1, so
//      this is a proper distribution for every s, and it tends to the label function as
//      tau -> 0. Lmode = cross-entropy -log P(label), averaged over labelled pairs whose side
//      is defined.
// Why: the planner consumes predicted interaction modes, so the predicted joint futures (not
// a separate classifier head) should realise the labelled outcome — who passes first. The
// surrogate pushes the winner's relative motion across the threshold in the labelled
// direction and is otherwise flat (a correct, confident mode contributes ~0).
#pragma once

#include <torch/torch.h>

#include <string>

#include "cogdrive/model/batch.h"
#include "cogdrive/model/network.h"

namespace cogdrive::model {

struct LossOptions {
  TORCH_ARG(double, cls_weight) = 0.2;     // weight of Lcls
  TORCH_ARG(double, mode_weight) = 0.01;   // weight of Lmode
  TORCH_ARG(double, margin) = 0.2;         // epsilon of the max-margin Lcls
  TORCH_ARG(double, cls_ce_weight) = 0.0;  // weight of the winner cross-entropy inside Lcls
  TORCH_ARG(std::string, cls_hinge) = "probability";  // "probability" (paper) or "logit"
  // "laplace", "gaussian" or "gaussian_correlated": the NLL's form; set from model.output_distribution.
  TORCH_ARG(std::string, nll) = "laplace";
  TORCH_ARG(double, nll_weight) = 1.0;     // weight of the Laplace NLL inside Lreg
  TORCH_ARG(double, yaw_weight) = 1.0;     // weight of (1 - cos) / 2 inside Lreg
  TORCH_ARG(double, mode_threshold_rad) = 0.35;  // threshold of the labels (interaction.threshold_rad)
  TORCH_ARG(double, mode_temperature_rad) = 0.1; // tau of the surrogate
  TORCH_ARG(double, position_scale_m) = 10.0;    // MSE unit
  // Weight of the focal's own regression term on top of the all-agent mean (0 = none).
  TORCH_ARG(double, focal_weight) = 4.0;
  // Weight of the other agents' mean FDE in the winner selection (>= 0); -1 selects the
  // winner by the mean FDE over all agents, focal included (the first design).
  TORCH_ARG(double, winner_others_weight) = 0.1;
  // Whose mode the other (non-focal) agents regress: "joint" = the scene's k* (modes stay
  // joint futures); "own" = each agent's own best mode by FDE (marginal winner-takes-all:
  // every agent's K modes spread over its own futures; the focal keeps k*).
  TORCH_ARG(std::string, others_winner) = "joint";
  // With per-agent scores (model.agent_scores): weight of the other agents' cross-entropy
  // -log p_a(own best mode), a mean over the non-focal agents with a future, added to Lcls.
  TORCH_ARG(double, agent_cls_weight) = 1.0;

 public:
  bool IsValid(std::string* why) const;
};

struct LossTerms {
  torch::Tensor total;  // scalar, differentiable
  torch::Tensor reg, cls, mode;     // scalars, differentiable
  torch::Tensor mse, nll, yaw;      // parts of reg
  torch::Tensor winner;             // [B] int64 winning joint mode
  torch::Tensor agent_winner;       // [B, A] int64 the mode each agent regresses (others_winner)
  torch::Tensor min_ade, min_fde;   // scalars (m), of the winner over all agents, no gradient
  torch::Tensor focal_min_fde;      // scalar (m): the focal's best-of-K FDE (eval's minFDE_K)
};

// The surrogate's soft mode probabilities for given trajectories (exposed for tests).
// focal [B, M, T+1, 2] and neighbour [B, M, T+1, 2] positions in one common frame (step 0 =
// current), side [B, M] -> [B, M, 3] probabilities of modes (-1, 0, +1).
torch::Tensor SoftInteractionModes(const torch::Tensor& focal, const torch::Tensor& neighbor,
                                   const torch::Tensor& side, double threshold_rad,
                                   double temperature_rad);

// The denominators of the loss's means: valid future agent-steps (all agents and the focal),
// scenes with a future, labelled neighbours. They depend on the batch alone. Data-parallel
// training sums them over the ranks' parts of a global batch and passes the sums to
// ComputeLoss, so each rank's loss is its share of the global batch's loss: the shares'
// gradients summed over the ranks are the gradient of one process on the whole batch.
struct LossNormalizers {
  double steps = 0, focal_steps = 0, scenes = 0, neighbours = 0;
  double others = 0;  // non-focal agents with a valid future step
};
LossNormalizers CountNormalizers(const Batch& batch);

// `global`: the denominators to divide by (nullptr: this batch's own, CountNormalizers).
LossTerms ComputeLoss(const NetOutput& out, const Batch& batch, const LossOptions& options,
                      const LossNormalizers* global = nullptr);

}  // namespace cogdrive::model
