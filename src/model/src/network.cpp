#include "cogdrive/model/network.h"

#include <cmath>

#include "cogdrive/core/scenario.h"
#include "cogdrive/features/scene_features.h"

namespace cogdrive::model {

namespace F = torch::nn::functional;
namespace feat = cogdrive::features;

namespace {

constexpr int kNumLaneTypes = 4;  // cogdrive::LaneType
// Logit given to masked keys: exp(-1e9 - max) is exactly 0 in float, unlike -inf it never
// yields NaN for a row whose keys are all masked.
constexpr double kMaskedLogit = -1e9;
// Attention groups with Lq * Lk * head width up to this many multiply-adds use broadcast
// products instead of bmm (AttentionImpl::forward).
constexpr int64_t kBroadcastAttentionLimit = 4096;

// Rows [B*N, ...] of `x` [B, N, D] gathered by index [B, N, E] -> [B, N, E, D].
torch::Tensor GatherTokens(const torch::Tensor& x, const torch::Tensor& index) {
  const int64_t B = x.size(0), N = x.size(1), D = x.size(2);
  const auto offset = torch::arange(B, index.options()).mul_(N).view({B, 1, 1});
  const auto flat = (index + offset).view({-1});
  return x.reshape({B * N, D}).index_select(0, flat).view({B, index.size(1), index.size(2), D});
}

}  // namespace

bool CogDriveNetOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* msg) {
    if (why) *why = msg;
    return false;
  };
  if (hidden() < 8) return fail("hidden: expected >= 8");
  if (heads() < 1 || hidden() % heads() != 0) return fail("heads: expected >= 1 and to divide hidden");
  if (encoder_layers() < 0) return fail("encoder_layers: expected >= 0");
  if (decoder_layers() < 0) return fail("decoder_layers: expected >= 0");
  if (modes() < 1) return fail("modes: expected >= 1");
  if (future_steps() < 1) return fail("future_steps: expected >= 1");
  if (!(dropout() >= 0.0 && dropout() < 1.0)) return fail("dropout: expected in [0, 1)");
  if (!(position_scale_m() > 0) || !(speed_scale_mps() > 0) || !(distance_scale_m() > 0))
    return fail("position_scale_m / speed_scale_mps / distance_scale_m: expected > 0");
  if (history_encoder() != "flat" && history_encoder() != "maxpool")
    return fail("history_encoder: expected \"flat\" or \"maxpool\"");
  if (history_steps() < 1) return fail("history_steps: expected >= 1");
  if (mode_score() != "focal" && mode_score() != "mean") return fail("mode_score: expected \"focal\" or \"mean\"");
  return true;
}

// ---------------------------------------------------------------------------------------
MlpImpl::MlpImpl(int64_t in, int64_t hidden, int64_t out) {
  fc1 = register_module("fc1", torch::nn::Linear(in, hidden));
  norm = register_module("norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({hidden})));
  fc2 = register_module("fc2", torch::nn::Linear(hidden, out));
}

torch::Tensor MlpImpl::forward(const torch::Tensor& x) {
  return fc2(torch::relu(norm(fc1(x))));
}

torch::Tensor MlpImpl::FirstLayerBlock(const torch::Tensor& x, int64_t offset, bool with_bias) {
  // [hidden, w]; contiguous: a strided weight view sends the product off the BLAS path
  const auto w = fc1->weight.narrow(1, offset, x.size(-1)).contiguous();
  return F::linear(x, w, with_bias ? fc1->bias : torch::Tensor());
}

torch::Tensor MlpImpl::Tail(const torch::Tensor& h) { return fc2(torch::relu(norm(h))); }

// ---------------------------------------------------------------------------------------
AttentionImpl::AttentionImpl(int64_t dim, int64_t heads, double dropout) : heads_(heads) {
  q = register_module("q", torch::nn::Linear(dim, dim));
  k = register_module("k", torch::nn::Linear(dim, dim));
  v = register_module("v", torch::nn::Linear(dim, dim));
  out = register_module("out", torch::nn::Linear(dim, dim));
  drop = register_module("drop", torch::nn::Dropout(dropout));
}

torch::Tensor AttentionImpl::forward(const torch::Tensor& query, const torch::Tensor& key,
                                     const torch::Tensor& value, const torch::Tensor& key_mask) {
  const int64_t M = query.size(0), Lq = query.size(1), Lk = key.size(1), D = query.size(2);
  const int64_t H = heads_, dh = D / H;
  const double inv_sqrt_dh = 1.0 / std::sqrt(static_cast<double>(dh));
  // Projections [M, L, D] (head h = columns [h dh, (h+1) dh)); inputs shared between q / k / v
  // (self-attention; keys = values everywhere here) go through one GEMM with stacked weights.
  torch::Tensor qp, kp, vp;
  if (query.is_same(key) && key.is_same(value)) {
    auto qkv = F::linear(query, torch::cat({q->weight, k->weight, v->weight}), torch::cat({q->bias, k->bias, v->bias}));
    qp = qkv.narrow(-1, 0, D), kp = qkv.narrow(-1, D, D), vp = qkv.narrow(-1, 2 * D, D);
  } else if (key.is_same(value)) {
    qp = q(query);
    auto kv = F::linear(key, torch::cat({k->weight, v->weight}), torch::cat({k->bias, v->bias}));
    kp = kv.narrow(-1, 0, D), vp = kv.narrow(-1, D, D);
  } else {
    qp = q(query), kp = k(key), vp = v(value);
  }
  // Small groups (the encoder's single query, the decoder's K modes) take broadcast products
  // on the projections' own memory layout, [M, Lq, Lk, H, dh], with no transposed copies:
  // LibTorch's CPU bmm runs one BLAS call per (group, head) above 400 multiply-adds, which
  // made the decoder's ~2000 tiny GEMMs per scene the largest cost, and broadcasting over
  // transposed [M, H, L, dh] views ran ~50x slower than over contiguous rows.
  if (Lq * Lk * dh <= kBroadcastAttentionLimit) {
    auto logits = (qp.view({M, Lq, 1, H, dh}) * kp.view({M, 1, Lk, H, dh})).sum(-1).mul_(inv_sqrt_dh);  // [M, Lq, Lk, H]
    if (key_mask.defined())
      logits.masked_fill_(key_mask.logical_not().view({M, 1, Lk, 1}), kMaskedLogit);
    auto weights = torch::softmax(logits, 2);                                          // [M, Lq, Lk, H]
    auto o = (weights.unsqueeze(-1) * vp.view({M, 1, Lk, H, dh})).sum(2);              // [M, Lq, H, dh]
    return drop(out(o.view({M, Lq, D})));
  }
  // [M, L, D] -> [M, H, L, dh]
  auto qh = qp.view({M, Lq, H, dh}).transpose(1, 2);
  auto kh = kp.view({M, Lk, H, dh}).transpose(1, 2);
  auto vh = vp.view({M, Lk, H, dh}).transpose(1, 2);
  auto logits = torch::matmul(qh, kh.transpose(2, 3)).mul_(inv_sqrt_dh);  // [M, H, Lq, Lk]
  if (key_mask.defined())
    logits.masked_fill_(key_mask.logical_not().view({M, 1, 1, Lk}), kMaskedLogit);
  auto weights = torch::softmax(logits, -1);
  auto o = torch::matmul(weights, vh).transpose(1, 2).reshape({M, Lq, D});  // [M, Lq, D]
  return drop(out(o));
}

// ---------------------------------------------------------------------------------------
FusionLayerImpl::FusionLayerImpl(int64_t dim, int64_t heads, double dropout) {
  edge_mlp = register_module("edge_mlp", Mlp(3 * dim, dim, dim));
  attn = register_module("attn", Attention(dim, heads, dropout));
  norm1 = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim})));
  ffn = register_module("ffn", Mlp(dim, 2 * dim, dim));
  norm2 = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim})));
  rel_mlp = register_module("rel_mlp", Mlp(dim, dim, dim));
}

std::pair<torch::Tensor, torch::Tensor> FusionLayerImpl::forward(const torch::Tensor& tokens,
                                                                 const torch::Tensor& rel,
                                                                 const torch::Tensor& edge_index,
                                                                 const torch::Tensor& edge_mask,
                                                                 int64_t rel_rows) {
  const int64_t B = tokens.size(0), N = tokens.size(1), D = tokens.size(2), E = edge_index.size(2);
  // C_ij = MLP([F_i, F_j, r_ij]) with the first layer split (MlpImpl): F_i and F_j are
  // projected once per token [B, N, D], the F_j projection is gathered along the edges.
  auto hi = edge_mlp->FirstLayerBlock(tokens, 0, /*with_bias=*/true);      // [B, N, D]
  auto hj = edge_mlp->FirstLayerBlock(tokens, D, /*with_bias=*/false);     // [B, N, D]
  auto h = edge_mlp->FirstLayerBlock(rel, 2 * D, /*with_bias=*/false);     // [B, N, E, D]
  h = h + GatherTokens(hj, edge_index) + hi.unsqueeze(2);
  auto c = edge_mlp->Tail(h);                                             // C_ij [B, N, E, D]
  auto ctx = c.view({B * N, E, D});
  auto a = attn(tokens.view({B * N, 1, D}), ctx, ctx, edge_mask.view({B * N, E}));  // [B*N, 1, D]
  auto x = norm1(tokens + a.view({B, N, D}));
  x = norm2(x + ffn(x));
  if (rel_rows < 0 || rel_rows >= N) return {x, rel + rel_mlp(c)};
  return {x, rel.narrow(1, 0, rel_rows) + rel_mlp(c.narrow(1, 0, rel_rows))};  // [B, R, E, D]
}

// ---------------------------------------------------------------------------------------
DecoderLayerImpl::DecoderLayerImpl(int64_t dim, int64_t heads, double dropout) {
  mode_attn = register_module("mode_attn", Attention(dim, heads, dropout));
  norm1 = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim})));
  agent_attn = register_module("agent_attn", Attention(dim, heads, dropout));
  norm2 = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim})));
  cross_attn = register_module("cross_attn", Attention(dim, heads, dropout));
  norm3 = register_module("norm3", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim})));
  ffn = register_module("ffn", Mlp(dim, 2 * dim, dim));
  norm4 = register_module("norm4", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim})));
}

torch::Tensor DecoderLayerImpl::forward(const torch::Tensor& queries, const torch::Tensor& agent_mask,
                                        const torch::Tensor& context,
                                        const torch::Tensor& context_mask) {
  const int64_t B = queries.size(0), A = queries.size(1), K = queries.size(2), D = queries.size(3);
  // The K modes of one agent look at each other (diversity).
  auto x = queries.reshape({B * A, K, D});
  x = norm1(x + mode_attn(x, x, x));
  // Within one joint mode k, every agent looks at every (real) agent (consistency).
  auto y = x.view({B, A, K, D}).transpose(1, 2).reshape({B * K, A, D});
  auto mask = agent_mask.unsqueeze(1).expand({B, K, A}).reshape({B * K, A});
  y = norm2(y + agent_attn(y, y, y, mask));
  // Each agent's queries read its encoder neighbourhood.
  auto z = y.view({B, K, A, D}).transpose(1, 2).reshape({B * A, K, D});
  z = norm3(z + cross_attn(z, context, context, context_mask));
  z = norm4(z + ffn(z));
  return z.view({B, A, K, D});
}

// ---------------------------------------------------------------------------------------
TokenEmbeddingImpl::TokenEmbeddingImpl(const CogDriveNetOptions& options) : options_(options) {
  const int64_t D = options.hidden();
  const int64_t channels = feat::kNumAgentHistoryChannels;
  const int64_t agent_in = options.history_encoder() == "flat" ? options.history_steps() * channels : channels;
  agent = register_module("agent", Mlp(agent_in, D, D));
  lane = register_module("lane", Mlp(feat::kNumLanePointChannels, D, D));
  rel = register_module("rel", Mlp(feat::kNumRelChannels, D, D));
  agent_type = register_module("agent_type", torch::nn::Embedding(kNumObjectTypes, D));
  lane_type = register_module("lane_type", torch::nn::Embedding(kNumLaneTypes, D));
  agent_norm = register_module("agent_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({D})));
  lane_norm = register_module("lane_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({D})));
}

std::pair<torch::Tensor, torch::Tensor> TokenEmbeddingImpl::forward(const Batch& batch) {
  const double ps = options_.position_scale_m(), vs = options_.speed_scale_mps(),
               ds = options_.distance_scale_m();
  const auto& h = batch.agent_history;  // [B, A, Th, C_a]
  const int64_t B = h.size(0), A = h.size(1), Th = h.size(2);
  auto scale = torch::tensor({1 / ps, 1 / ps, 1 / ps, 1 / ps, 1.0, 1.0, 1 / vs, 1 / vs, 1.0},
                             h.options());
  auto step_valid = h.select(-1, feat::kHistValid).gt(0.5);  // [B, A, Th]
  torch::Tensor agent_tokens;                                 // [B, A, D]
  if (options_.history_encoder() == "flat") {
    // One MLP over the whole history [B, A, Th * C_a] -> [B, A, D]; invalid steps are zeros.
    agent_tokens = agent((h * scale).reshape({B, A, Th * feat::kNumAgentHistoryChannels}));
  } else {
    // Per-step MLP, max over valid steps. [B, A, Th, C_a] -> [B, A, D]
    auto per_step = agent(h * scale).masked_fill(step_valid.logical_not().unsqueeze(-1), kMaskedLogit);
    agent_tokens = std::get<0>(per_step.max(2));
  }
  agent_tokens = agent_tokens.masked_fill(step_valid.any(2).logical_not().unsqueeze(-1), 0.0);
  agent_tokens = agent_norm(agent_tokens + agent_type(batch.agent_type));
  // Lanes: per-point MLP, max over points. [B, L, P, C_l] -> [B, L, D]
  const auto& lf = batch.lane_features;
  auto lscale = torch::tensor({1 / ps, 1 / ps, 1.0, 1.0, 1.0}, lf.options());
  auto lane_tokens = std::get<0>(lane(lf * lscale).max(2));
  lane_tokens = lane_norm(lane_tokens + lane_type(batch.lane_type));

  auto tokens = torch::cat({agent_tokens, lane_tokens}, 1);              // [B, N, D]
  auto token_mask = torch::cat({batch.agent_mask, batch.lane_mask}, 1);  // [B, N]
  tokens = tokens.masked_fill(token_mask.logical_not().unsqueeze(-1), 0.0);
  // Relative poses [B, N, E, 5] -> [B, N, E, D]
  auto rscale = torch::tensor({1.0, 1.0, 1.0, 1.0, 1 / ds}, lf.options());
  return {tokens, rel(batch.edge_rel * rscale)};
}

// ---------------------------------------------------------------------------------------
EncoderImpl::EncoderImpl(const CogDriveNetOptions& o) {
  for (int64_t l = 0; l < o.encoder_layers(); ++l)
    layers->push_back(FusionLayer(o.hidden(), o.heads(), o.dropout()));
  register_module("layers", layers);
}

std::pair<torch::Tensor, torch::Tensor> EncoderImpl::forward(torch::Tensor tokens, torch::Tensor rel,
                                                             const Batch& batch) {
  const int64_t A = batch.agent_mask.size(1);
  for (size_t l = 0; l < layers->size(); ++l) {
    const int64_t rel_rows = l + 1 == layers->size() ? A : -1;  // the decoder reads agents' edges only
    std::tie(tokens, rel) =
        layers->ptr(l)->as<FusionLayer>()->forward(tokens, rel, batch.edge_index, batch.edge_mask, rel_rows);
  }
  return {tokens, rel};
}

// ---------------------------------------------------------------------------------------
DecoderImpl::DecoderImpl(const CogDriveNetOptions& o) : options_(o) {
  const int64_t D = o.hidden(), K = o.modes(), T = o.future_steps();
  anchors = register_parameter("anchors", torch::randn({K, D}) * 0.5);
  query_mlp = register_module("query_mlp", Mlp(2 * D, D, D));
  context_mlp = register_module("context_mlp", Mlp(2 * D, D, D));
  for (int64_t l = 0; l < o.decoder_layers(); ++l) layers->push_back(DecoderLayer(D, o.heads(), o.dropout()));
  register_module("layers", layers);
  traj_head = register_module("traj_head", Mlp(D, 2 * D, T * 4));
  yaw_head = register_module("yaw_head", Mlp(D, D, T * 2));
  score_head = register_module("score_head", Mlp(D, D, 1));
}

NetOutput DecoderImpl::forward(const torch::Tensor& tokens, const torch::Tensor& rel, const Batch& batch) {
  const int64_t B = tokens.size(0), A = batch.agent_mask.size(1), E = batch.edge_index.size(2);
  const int64_t D = options_.hidden(), K = options_.modes(), T = options_.future_steps();
  const double ps = options_.position_scale_m();
  // Queries: anchor_k + MLP([F_agent, F_ego]). [B, A, K, D]
  auto fa = tokens.narrow(1, 0, A);                               // [B, A, D]
  auto ego = tokens.select(1, 0).unsqueeze(1).expand({B, A, D});  // [B, A, D]
  auto q = (options_.modality_queries() ? query_mlp(torch::cat({fa, ego}, -1)) : fa).unsqueeze(2) +
           anchors.view({1, 1, K, D});
  // Context of agent a: MLP([F_j, r_aj]) over its encoder neighbours j, the first layer
  // split as in the encoder (F_j projected per token, then gathered). [B*A, E, D]
  auto agent_edges = batch.edge_index.narrow(1, 0, A);                          // [B, A, E]
  auto hj = context_mlp->FirstLayerBlock(tokens, 0, /*with_bias=*/true);        // [B, N, D]
  auto h = context_mlp->FirstLayerBlock(rel.narrow(1, 0, A), D, /*with_bias=*/false);  // [B, A, E, D]
  auto ctx = context_mlp->Tail(h + GatherTokens(hj, agent_edges)).reshape({B * A, E, D});
  auto ctx_mask = batch.edge_mask.narrow(1, 0, A).reshape({B * A, E});
  for (const auto& layer : *layers) q = layer->as<DecoderLayer>()->forward(q, batch.agent_mask, ctx, ctx_mask);

  NetOutput out;
  auto traj = traj_head(q).view({B, A, K, T, 4});
  out.positions = traj.narrow(-1, 0, 2) * ps;
  if (options_.cv_residual()) {
    // + constant velocity: v (m/s, agent frame, last observed step) * t, t = 0.1 s .. T * 0.1 s.
    auto v = batch.agent_history.select(2, batch.agent_history.size(2) - 1)
                 .narrow(-1, feat::kHistVx, 2);                             // [B, A, 2]
    auto t = torch::arange(1, T + 1, v.options()).mul_(0.1).view({1, 1, 1, T, 1});
    out.positions = out.positions + v.view({B, A, 1, 1, 2}) * t;
  }
  // softplus(x) = max(x, 0) + log1p(exp(-|x|)), written out: LibTorch 1.13's CPU softplus
  // calls scalar log1pf / expf per element (~4 % of a forward pass), these ops vectorise.
  auto raw = traj.narrow(-1, 2, 2);
  out.scales = (torch::relu(raw) + torch::log1p(torch::exp(-raw.abs())) + 0.01) * (ps * 0.1);  // >= 1 cm
  auto yaw = yaw_head(q).view({B, A, K, T, 2});
  out.yaw = torch::atan2(yaw.select(-1, 1), yaw.select(-1, 0) + 1e-6);
  if (options_.mode_score() == "focal") {
    out.mode_logits = score_head(q.select(1, 0)).squeeze(-1);   // [B, K]
  } else {
    auto scores = score_head(q).squeeze(-1);                     // [B, A, K]
    auto w = batch.agent_mask.to(scores.dtype()).unsqueeze(-1);  // [B, A, 1]
    out.mode_logits = (scores * w).sum(1) / w.sum(1).clamp_min(1.0);  // [B, K]
  }
  return out;
}

// ---------------------------------------------------------------------------------------
CogDriveNetImpl::CogDriveNetImpl(const CogDriveNetOptions& options) : options_(options) {
  embed = register_module("embed", TokenEmbedding(options));
  encoder = register_module("encoder", Encoder(options));
  decoder = register_module("decoder", Decoder(options));
}

NetOutput CogDriveNetImpl::forward(const Batch& batch) {
  auto [tokens, rel] = embed(batch);
  std::tie(tokens, rel) = encoder(tokens, rel, batch);
  return decoder(tokens, rel, batch);
}

int64_t CountParameters(const torch::nn::Module& module) {
  int64_t n = 0;
  for (const auto& p : module.parameters())
    if (p.requires_grad()) n += p.numel();
  return n;
}

}  // namespace cogdrive::model
