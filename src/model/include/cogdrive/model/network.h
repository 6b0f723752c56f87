// cogdrive/model/network.h — the CogDrive prediction network (LibTorch).
//
//   embed.agent / embed.lane / embed.rel   three MLP embeddings; agents over their flattened
//                                          history (or max-pooled per step), lanes max-pool
//                                          over points
//   encoder.layers.{l}                     symmetric fusion layers on k-nearest-token edges:
//                                          C_ij = MLP([F_i, F_j, r_ij]);
//                                          F <- LN(F + MHA(F, C, C)); F <- LN(F + FFN(F));
//                                          r <- MLP(C) + r
//   decoder.anchors, decoder.query_mlp     K queries per agent: learned anchor_k +
//                                          MLP([F_agent, F_ego]) (modality-guided queries)
//   decoder.layers.{l}                     mode self-attention (the K queries of an agent),
//                                          agent self-attention (all agents of one joint
//                                          mode k), cross-attention to the agent's encoder
//                                          neighbourhood (keys F_j + r_ij), feed-forward
//   decoder.traj_head / yaw_head / score_head (/ corr_head: "gaussian_correlated")
//                                          Laplace mixture (mean, scale per step), yaw per
//                                          step, one score per joint mode
//
// Joint modes: mode k of every agent of a scene is one joint future; the score of mode k is
// the focal's score for it (or the mean over the scene's agents, model.mode_score), so
// `mode_logits` is [B, K].
// Frames: every agent's outputs are in that agent's own frame (features/scene_features.h).
// Device: everything follows the module's device (Batch::To moves the inputs).
#pragma once

#include <torch/torch.h>

#include "cogdrive/model/batch.h"

namespace cogdrive::model {

struct CogDriveNetOptions {
  TORCH_ARG(int64_t, hidden) = 64;           // token width D
  TORCH_ARG(int64_t, heads) = 4;             // attention heads (hidden % heads == 0)
  TORCH_ARG(int64_t, encoder_layers) = 2;    // L_e
  TORCH_ARG(int64_t, decoder_layers) = 2;    // L_d
  TORCH_ARG(int64_t, modes) = 6;             // K joint modes
  TORCH_ARG(int64_t, future_steps) = 60;     // T_f, must match features.future_steps
  TORCH_ARG(double, dropout) = 0.0;          // in attention outputs and feed-forwards
  // Input / output normalisation: positions and displacements are divided by
  // position_scale_m, velocities by speed_scale_mps, relative distances by
  // distance_scale_m; the trajectory head's outputs are multiplied by position_scale_m.
  TORCH_ARG(double, position_scale_m) = 10.0;
  TORCH_ARG(double, speed_scale_mps) = 10.0;
  TORCH_ARG(double, distance_scale_m) = 50.0;
  // Agent history embedding: "flat" = one MLP over the whole history [T_h * C_a] (keeps the
  // order of the steps, and costs one row per agent instead of one per step); "maxpool" =
  // the first design, a per-step MLP max-pooled over the valid steps (order only through
  // the positions).
  TORCH_ARG(std::string, history_encoder) = "flat";
  // Trajectory head predicts the offset from constant velocity (the last observed velocity
  // held, in the agent frame) instead of absolute positions.
  TORCH_ARG(bool, cv_residual) = true;
  // Modality-guided queries: query_{a,k} = anchor_k + MLP([F_a, F_ego]). false (ablation):
  // query_{a,k} = anchor_k + F_a, no ego-conditioned query MLP.
  TORCH_ARG(bool, modality_queries) = true;
  // Joint-mode score: "focal" = the score of the focal's (agent 0's) query for mode k, which
  // has attended to every agent of joint mode k in the decoder; "mean" = the mean of every
  // agent's score (the first design: the focal's say shrinks as the scene grows).
  TORCH_ARG(std::string, mode_score) = "focal";
  // Per-agent (marginal) mode scores: the score head also scores every agent's own K
  // queries, NetOutput::agent_logits [B, A, K]; softmax over k = that agent's probability
  // of its mode k being its best. The joint mode_logits are unchanged (mode_score). false:
  // joint scores only (checkpoints written before this key).
  TORCH_ARG(bool, agent_scores) = false;
  // What the position scales are: "laplace" (b per agent-frame axis, variance 2 b^2; the
  // shipped models), "gaussian" (sigma per axis, variance sigma^2, no correlation) or
  // "gaussian_correlated" (sigma per axis and the correlation rho of the two, from
  // decoder.corr_head: the paper's Gaussian with a full 2 x 2 Sigma). The loss's NLL and the
  // predictor's covariances follow it.
  TORCH_ARG(std::string, output_distribution) = "laplace";
  // T_h, set from features.history_steps by ParseModelConfig (the flat encoder's input).
  TORCH_ARG(int64_t, history_steps) = 50;

public:
  // False (and *why names the field) when out of range.
  bool IsValid(std::string* why) const;
};

// Two-layer perceptron: Linear -> LayerNorm -> ReLU -> Linear.
//
// The first layer can also be applied in column blocks, since
//   fc1(cat(x_0, x_1, ...)) == sum_b x_b W_b^T + bias,
// which lets a caller project per-token inputs once and gather the projections along edges
// instead of projecting every edge's concatenated input (FusionLayer, decoder context):
//   forward(cat({fi, fj, r}, -1)) == Tail(FirstLayerBlock(fi, 0, true) +
//                                         FirstLayerBlock(fj, D, false) +
//                                         FirstLayerBlock(r, 2 * D, false))
class MlpImpl : public torch::nn::Module {
 public:
  MlpImpl(int64_t in, int64_t hidden, int64_t out);
  torch::Tensor forward(const torch::Tensor& x);  // [..., in] -> [..., out]
  // x [..., w] times the input columns [offset, offset + w) of fc1, plus fc1's bias when
  // with_bias -> [..., hidden].
  torch::Tensor FirstLayerBlock(const torch::Tensor& x, int64_t offset, bool with_bias);
  const torch::Tensor& FirstLayerWeight() const { return fc1->weight; }  // [hidden, in]
  const torch::Tensor& FirstLayerBias() const { return fc1->bias; }      // [hidden]
  // LayerNorm -> ReLU -> fc2 on the first layer's output h [..., hidden] -> [..., out].
  torch::Tensor Tail(const torch::Tensor& h);
  // LayerNorm -> ReLU only: the activation u [..., hidden] that fc2 reads.
  torch::Tensor Hidden(const torch::Tensor& h);
  // A linear map (weight [n, out], bias [n]) applied to this MLP's output without forming
  // it: linear(fc2(u), weight, bias) == linear(u, weight fc2.W, weight fc2.b + bias), one
  // GEMM of width n on u [..., hidden] -> [..., n]. Used where the output only feeds linear
  // maps (the encoder's edge features C_ij feed the attention's key / value projections and
  // the rel MLP's first layer).
  torch::Tensor FoldedLinear(const torch::Tensor& u, const torch::Tensor& weight, const torch::Tensor& bias);
  // The folded map itself, (weight fc2.W [n, hidden], weight fc2.b + bias [n]), for callers
  // that apply it to several row blocks.
  std::pair<torch::Tensor, torch::Tensor> Fold(const torch::Tensor& weight, const torch::Tensor& bias);
  // Sets fc2's weight and bias to 0: the output starts at 0 (a new head added to a trained
  // network, e.g. the correlation head, starts as the network was).
  void ZeroOutput();

 private:
  torch::nn::Linear fc1{nullptr}, fc2{nullptr};
  torch::nn::LayerNorm norm{nullptr};
};
TORCH_MODULE(Mlp);

// Multi-head attention over a set of keys per query group.
class AttentionImpl : public torch::nn::Module {
 public:
  AttentionImpl(int64_t dim, int64_t heads, double dropout);
  // query [M, Lq, D], key / value [M, Lk, D], key_mask [M, Lk] (true = attend) or undefined
  // -> [M, Lq, D]. Masked keys get exactly zero weight; a group with no valid key attends
  // uniformly (its output is then ignored by the caller), so padding never produces NaN.
  torch::Tensor forward(const torch::Tensor& query, const torch::Tensor& key,
                        const torch::Tensor& value, const torch::Tensor& key_mask = {});
  // The same in two steps, for callers that make the key / value projections themselves:
  // the stacked [2D, D] weight and [2D] bias of the key and value projections (rows
  // [0, D) = key), the query projection, and attention on projections qp [M, Lq, D],
  // kp / vp [M, Lk, D] (as q / k / v produce them) -> [M, Lq, D].
  std::pair<torch::Tensor, torch::Tensor> KeyValueWeights() const;
  torch::Tensor Query(const torch::Tensor& query);
  torch::Tensor Attend(const torch::Tensor& qp, const torch::Tensor& kp, const torch::Tensor& vp,
                       const torch::Tensor& key_mask = {});

 private:
  int64_t heads_;
  torch::nn::Linear q{nullptr}, k{nullptr}, v{nullptr}, out{nullptr};
  torch::nn::Dropout drop{nullptr};
};
TORCH_MODULE(Attention);

// One symmetric fusion layer of the encoder.
class FusionLayerImpl : public torch::nn::Module {
 public:
  FusionLayerImpl(int64_t dim, int64_t heads, double dropout);
  // tokens [B, N, D], rel [B, N, E, D], edge_index [B, N, E] (int64, in [0, N)),
  // edge_mask [B, N, E] -> (tokens [B, N, D], rel [B, R, E, D]) updated, where R = rel_rows
  // (the first R tokens' edges; all N when rel_rows < 0). The last encoder layer updates
  // only the agents' edges: the decoder reads no others.
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& tokens,
                                                  const torch::Tensor& rel,
                                                  const torch::Tensor& edge_index,
                                                  const torch::Tensor& edge_mask,
                                                  int64_t rel_rows = -1);
  // forward() in row blocks: what every block shares (Shared: the projection of every token
  // that the edges gather, and the folded edge weights), then token rows [begin, end) given
  // it -> (tokens [B, end - begin, D], rel of those rows below rel_rows). Rows depend on each
  // other only through the shared projection, so blocks can run concurrently (EncoderImpl).
  struct Shared {
    torch::Tensor neighbour_projection;  // [B, N, D]
    torch::Tensor kv_weight, kv_bias;    // edge hidden u -> attention keys / values, [2D, D], [2D]
    torch::Tensor rel_weight, rel_bias;  // edge hidden u -> rel_mlp's first layer, [D, D], [D]
  };
  Shared Prepare(const torch::Tensor& tokens);
  std::pair<torch::Tensor, torch::Tensor> ForwardRows(const torch::Tensor& tokens, const Shared& shared,
                                                      const torch::Tensor& rel,
                                                      const torch::Tensor& edge_index,
                                                      const torch::Tensor& edge_mask, int64_t begin,
                                                      int64_t end, int64_t rel_rows);

 private:
  Mlp edge_mlp{nullptr}, rel_mlp{nullptr}, ffn{nullptr};
  Attention attn{nullptr};
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr};
};
TORCH_MODULE(FusionLayer);

class DecoderLayerImpl : public torch::nn::Module {
 public:
  DecoderLayerImpl(int64_t dim, int64_t heads, double dropout);
  // queries [B, A, K, D]; agent_mask [B, A]; context [B*A, E, D] keys of each agent's
  // encoder neighbourhood with context_mask [B*A, E] -> queries [B, A, K, D].
  torch::Tensor forward(const torch::Tensor& queries, const torch::Tensor& agent_mask,
                        const torch::Tensor& context, const torch::Tensor& context_mask);
  // forward() = ContextStep(AgentStep(ModeStep(q))). ModeStep and ContextStep work per agent
  // (queries [B, a, K, D] of any agent subset, with that subset's context rows [B*a, E, D]),
  // AgentStep per joint mode (queries [B, A, k, D] of any mode subset, all agents): the
  // pieces the decoder splits over CPU row blocks.
  torch::Tensor ModeStep(const torch::Tensor& queries);
  torch::Tensor AgentStep(const torch::Tensor& queries, const torch::Tensor& agent_mask);
  torch::Tensor ContextStep(const torch::Tensor& queries, const torch::Tensor& context,
                            const torch::Tensor& context_mask);

 private:
  Attention mode_attn{nullptr}, agent_attn{nullptr}, cross_attn{nullptr};
  Mlp ffn{nullptr};
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr}, norm3{nullptr}, norm4{nullptr};
};
TORCH_MODULE(DecoderLayer);

struct NetOutput {
  torch::Tensor positions;    // [B, A, K, T, 2] mean positions, m, agent frame
  torch::Tensor scales;       // [B, A, K, T, 2] Laplace b or Gaussian sigma (> 0), m (output_distribution)
  torch::Tensor correlation;  // [B, A, K, T] rho of the agent-frame axes in (-0.95, 0.95)
                              // ("gaussian_correlated"), else undefined
  torch::Tensor yaw;          // [B, A, K, T] heading relative to the current heading, rad
  torch::Tensor mode_logits;  // [B, K] joint-mode scores; softmax = mode probabilities
  torch::Tensor agent_logits; // [B, A, K] per-agent mode scores (agent_scores), else undefined
};

// embed.{agent, lane, rel, agent_type, lane_type, agent_norm, lane_norm}
class TokenEmbeddingImpl : public torch::nn::Module {
 public:
  explicit TokenEmbeddingImpl(const CogDriveNetOptions& options);
  // -> tokens [B, N, D] (padded tokens zero) and edge features [B, N, E, D].
  std::pair<torch::Tensor, torch::Tensor> forward(const Batch& batch);

 private:
  friend class CogDriveNetImpl;
  int cpu_workers_ = 1;  // CogDriveNetImpl::SetCpuWorkers
  CogDriveNetOptions options_;
  Mlp agent{nullptr}, lane{nullptr}, rel{nullptr};
  torch::nn::Embedding agent_type{nullptr}, lane_type{nullptr};
  torch::nn::LayerNorm agent_norm{nullptr}, lane_norm{nullptr};
};
TORCH_MODULE(TokenEmbedding);

// encoder.layers.{l}
class EncoderImpl : public torch::nn::Module {
 public:
  explicit EncoderImpl(const CogDriveNetOptions& options);
  std::pair<torch::Tensor, torch::Tensor> forward(torch::Tensor tokens, torch::Tensor rel,
                                                  const Batch& batch);

 private:
  friend class CogDriveNetImpl;
  int cpu_workers_ = 1;  // CogDriveNetImpl::SetCpuWorkers
  torch::nn::ModuleList layers;
};
TORCH_MODULE(Encoder);

// decoder.{anchors, query_mlp, context_mlp, layers.{l}, traj_head, yaw_head, score_head}
class DecoderImpl : public torch::nn::Module {
 public:
  explicit DecoderImpl(const CogDriveNetOptions& options);
  // tokens [B, N, D], rel [B, R, E, D] (R >= A: at least the agents' edges) from the encoder.
  NetOutput forward(const torch::Tensor& tokens, const torch::Tensor& rel, const Batch& batch);

 private:
  friend class CogDriveNetImpl;
  int cpu_workers_ = 1;  // CogDriveNetImpl::SetCpuWorkers
  CogDriveNetOptions options_;
  torch::Tensor anchors;  // [K, D]
  Mlp query_mlp{nullptr}, context_mlp{nullptr};
  torch::nn::ModuleList layers;
  Mlp traj_head{nullptr}, yaw_head{nullptr}, score_head{nullptr};
  Mlp corr_head{nullptr};  // "gaussian_correlated" only
};
TORCH_MODULE(Decoder);

class CogDriveNetImpl : public torch::nn::Module {
 public:
  explicit CogDriveNetImpl(const CogDriveNetOptions& options);
  NetOutput forward(const Batch& batch);
  const CogDriveNetOptions& options() const { return options_; }
  // CPU inference (no autograd) in this many concurrent row blocks: the rel embedding, each
  // encoder layer and the decoder's per-agent and per-mode steps split their rows, block 0
  // on the calling thread and the rest on LibTorch's inter-op pool. The network function is
  // unchanged (outputs equal within float rounding); training and other devices run one
  // block. Meant for a process whose torch intra-op pool has 1 thread (model/threads.h):
  // measured on 2 cores, ops of this size gain less from OpenMP's per-op splitting than
  // they lose to its synchronisation.
  void SetCpuWorkers(int workers);
  int cpu_workers() const { return cpu_workers_; }

 private:
  CogDriveNetOptions options_;
  int cpu_workers_ = 1;
  TokenEmbedding embed{nullptr};
  Encoder encoder{nullptr};
  Decoder decoder{nullptr};
};
TORCH_MODULE(CogDriveNet);

// Trainable parameter count.
int64_t CountParameters(const torch::nn::Module& module);

}  // namespace cogdrive::model
