#include "cogdrive/model/network.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <future>
#include <type_traits>
#include <vector>

#if defined(__SSE__)
#include <xmmintrin.h>
#endif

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

// fn(block, begin, end) on `workers` contiguous, near-equal row blocks of [0, n) at once (the
// same blocks for the same n and workers): block 0 on
// the calling thread, the others as tasks on LibTorch's inter-op pool (at::launch carries the
// grad / inference mode along; the FTZ/DAZ flags, per thread, are copied here). Results in
// block order; waits for every block before returning or rethrowing the first exception.
template <class Fn>
auto RunRowBlocks(int64_t n, int workers, const Fn& fn)
    -> std::vector<std::invoke_result_t<Fn, int64_t, int64_t, int64_t>> {
  using Result = std::invoke_result_t<Fn, int64_t, int64_t, int64_t>;
  const int64_t w = std::max<int64_t>(1, std::min<int64_t>(workers, n));
  std::vector<Result> out(w);
  std::vector<std::promise<void>> done(w);
  std::vector<std::future<void>> pending;
#if defined(__SSE__)
  const unsigned int csr = _mm_getcsr();
#endif
  for (int64_t i = 1; i < w; ++i) {
    pending.push_back(done[i].get_future());
    at::launch([&, i]() {
#if defined(__SSE__)
      _mm_setcsr(csr);
#endif
      try {
        out[i] = fn(i, n * i / w, n * (i + 1) / w);
        done[i].set_value();
      } catch (...) {
        done[i].set_exception(std::current_exception());
      }
    });
  }
  std::exception_ptr first;
  try {
    out[0] = fn(0, 0, n / w);
  } catch (...) {
    first = std::current_exception();
  }
  for (auto& f : pending) {
    try {
      f.get();
    } catch (...) {
      if (!first) first = std::current_exception();
    }
  }
  if (first) std::rethrow_exception(first);
  return out;
}

// Row blocks of a CPU inference pass (no autograd), else the whole range on this thread.
int BlocksFor(int workers, const torch::Tensor& like) {
  return workers > 1 && like.device().is_cpu() && !torch::GradMode::is_enabled() ? workers : 1;
}

// The blocks' tensors concatenated along `dim` (empty blocks skipped).
torch::Tensor CatRows(const std::vector<torch::Tensor>& blocks, int64_t dim = 1) {
  if (blocks.size() == 1) return blocks.front();
  std::vector<torch::Tensor> nonempty;
  for (const auto& b : blocks)
    if (b.size(dim) > 0) nonempty.push_back(b);
  return nonempty.size() == 1 ? nonempty.front() : torch::cat(nonempty, dim);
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
  if (output_distribution() != "laplace" && output_distribution() != "gaussian" &&
      output_distribution() != "gaussian_correlated")
    return fail("output_distribution: expected \"laplace\", \"gaussian\" or \"gaussian_correlated\"");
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

torch::Tensor MlpImpl::Tail(const torch::Tensor& h) { return fc2(Hidden(h)); }

void MlpImpl::ZeroOutput() {
  torch::NoGradGuard no_grad;
  fc2->weight.zero_();
  fc2->bias.zero_();
}

torch::Tensor MlpImpl::Hidden(const torch::Tensor& h) { return torch::relu(norm(h)); }

torch::Tensor MlpImpl::FoldedLinear(const torch::Tensor& u, const torch::Tensor& weight, const torch::Tensor& bias) {
  const auto [w, b] = Fold(weight, bias);
  return F::linear(u, w, b);
}

std::pair<torch::Tensor, torch::Tensor> MlpImpl::Fold(const torch::Tensor& weight, const torch::Tensor& bias) {
  return {weight.mm(fc2->weight), torch::addmv(bias, weight, fc2->bias)};
}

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
  // Projections [M, L, D] (head h = columns [h dh, (h+1) dh)); inputs shared between q / k / v
  // (self-attention; keys = values everywhere here) go through one GEMM with stacked weights.
  const int64_t D = query.size(2);
  torch::Tensor qp, kp, vp;
  if (query.is_same(key) && key.is_same(value)) {
    auto qkv = F::linear(query, torch::cat({q->weight, k->weight, v->weight}), torch::cat({q->bias, k->bias, v->bias}));
    qp = qkv.narrow(-1, 0, D), kp = qkv.narrow(-1, D, D), vp = qkv.narrow(-1, 2 * D, D);
  } else if (key.is_same(value)) {
    qp = q(query);
    const auto [w, b] = KeyValueWeights();
    auto kv = F::linear(key, w, b);
    kp = kv.narrow(-1, 0, D), vp = kv.narrow(-1, D, D);
  } else {
    qp = q(query), kp = k(key), vp = v(value);
  }
  return Attend(qp, kp, vp, key_mask);
}

std::pair<torch::Tensor, torch::Tensor> AttentionImpl::KeyValueWeights() const {
  return {torch::cat({k->weight, v->weight}), torch::cat({k->bias, v->bias})};
}

torch::Tensor AttentionImpl::Query(const torch::Tensor& query) { return q(query); }

torch::Tensor AttentionImpl::Attend(const torch::Tensor& qp, const torch::Tensor& kp, const torch::Tensor& vp,
                                    const torch::Tensor& key_mask) {
  const int64_t M = qp.size(0), Lq = qp.size(1), Lk = kp.size(1), D = qp.size(2);
  const int64_t H = heads_, dh = D / H;
  const double inv_sqrt_dh = 1.0 / std::sqrt(static_cast<double>(dh));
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
  return ForwardRows(tokens, Prepare(tokens), rel, edge_index, edge_mask, 0, tokens.size(1), rel_rows);
}

FusionLayerImpl::Shared FusionLayerImpl::Prepare(const torch::Tensor& tokens) {
  Shared s;
  s.neighbour_projection = edge_mlp->FirstLayerBlock(tokens, tokens.size(2), /*with_bias=*/false);
  // C_ij = fc2(u) only feeds linear maps: the attention's key / value projections and, for
  // the rows whose edges are updated, rel_mlp's first layer. fc2 is folded into them
  // (MlpImpl::Fold), so C is never formed: one GEMM instead of two per edge row.
  const auto [w, b] = attn->KeyValueWeights();
  std::tie(s.kv_weight, s.kv_bias) = edge_mlp->Fold(w, b);
  std::tie(s.rel_weight, s.rel_bias) = edge_mlp->Fold(rel_mlp->FirstLayerWeight(), rel_mlp->FirstLayerBias());
  return s;
}

std::pair<torch::Tensor, torch::Tensor> FusionLayerImpl::ForwardRows(
    const torch::Tensor& tokens, const Shared& shared, const torch::Tensor& rel,
    const torch::Tensor& edge_index, const torch::Tensor& edge_mask, int64_t begin, int64_t end, int64_t rel_rows) {
  const int64_t B = tokens.size(0), N = tokens.size(1), D = tokens.size(2), E = edge_index.size(2);
  const int64_t n = end - begin;
  const bool whole = begin == 0 && end == N;
  const auto t = whole ? tokens : tokens.narrow(1, begin, n);  // [B, n, D]
  const auto r = whole ? rel : rel.narrow(1, begin, n);        // [B, n, E, D]
  const auto index = whole ? edge_index : edge_index.narrow(1, begin, n);
  const auto mask = (whole ? edge_mask : edge_mask.narrow(1, begin, n)).reshape({B * n, E});
  // C_ij = MLP([F_i, F_j, r_ij]) with the first layer split (MlpImpl): F_i and F_j are
  // projected once per token, the F_j projection (of all N tokens) gathered along the edges.
  auto hi = edge_mlp->FirstLayerBlock(t, 0, /*with_bias=*/true);   // [B, n, D]
  auto h = edge_mlp->FirstLayerBlock(r, 2 * D, /*with_bias=*/false);  // [B, n, E, D]
  h = h + GatherTokens(shared.neighbour_projection, index) + hi.unsqueeze(2);
  auto u = edge_mlp->Hidden(h);                                                   // [B, n, E, D]
  auto kv = F::linear(u, shared.kv_weight, shared.kv_bias);                       // [B, n, E, 2D]
  auto kp = kv.narrow(-1, 0, D).view({B * n, E, D});
  auto vp = kv.narrow(-1, D, D).view({B * n, E, D});
  auto a = attn->Attend(attn->Query(t.reshape({B * n, 1, D})), kp, vp, mask);  // [B*n, 1, D]
  auto x = norm1(t + a.view({B, n, D}));
  x = norm2(x + ffn(x));
  // Edges updated: rows [begin, end) that are below rel_rows (all when rel_rows < 0).
  const int64_t rows = rel_rows < 0 ? N : std::min(rel_rows, N);
  const int64_t R = std::clamp<int64_t>(rows - begin, 0, n);
  if (R == 0) return {x, r.narrow(1, 0, 0)};
  auto rel_h = F::linear(R == n ? u : u.narrow(1, 0, R), shared.rel_weight, shared.rel_bias);  // [B, R, E, D]
  return {x, (R == n ? r : r.narrow(1, 0, R)) + rel_mlp->Tail(rel_h)};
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
  return ContextStep(AgentStep(ModeStep(queries), agent_mask), context, context_mask);
}

torch::Tensor DecoderLayerImpl::ModeStep(const torch::Tensor& queries) {
  const int64_t B = queries.size(0), A = queries.size(1), K = queries.size(2), D = queries.size(3);
  auto x = queries.reshape({B * A, K, D});
  x = norm1(x + mode_attn(x, x, x));
  return x.view({B, A, K, D});
}

torch::Tensor DecoderLayerImpl::AgentStep(const torch::Tensor& queries, const torch::Tensor& agent_mask) {
  const int64_t B = queries.size(0), A = queries.size(1), K = queries.size(2), D = queries.size(3);
  auto y = queries.transpose(1, 2).reshape({B * K, A, D});
  auto mask = agent_mask.unsqueeze(1).expand({B, K, A}).reshape({B * K, A});
  y = norm2(y + agent_attn(y, y, y, mask));
  return y.view({B, K, A, D}).transpose(1, 2);  // [B, A, K, D], strided
}

torch::Tensor DecoderLayerImpl::ContextStep(const torch::Tensor& queries, const torch::Tensor& context,
                                            const torch::Tensor& context_mask) {
  const int64_t B = queries.size(0), A = queries.size(1), K = queries.size(2), D = queries.size(3);
  auto z = queries.reshape({B * A, K, D});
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
  const int blocks = BlocksFor(cpu_workers_, tokens);
  if (blocks == 1) return {tokens, rel(batch.edge_rel * rscale)};
  const auto parts = RunRowBlocks(batch.edge_rel.size(1), blocks, [&](int64_t, int64_t b, int64_t e) {
    return rel(batch.edge_rel.narrow(1, b, e - b) * rscale);
  });
  return {tokens, CatRows(parts)};
}

// ---------------------------------------------------------------------------------------
EncoderImpl::EncoderImpl(const CogDriveNetOptions& o) {
  for (int64_t l = 0; l < o.encoder_layers(); ++l)
    layers->push_back(FusionLayer(o.hidden(), o.heads(), o.dropout()));
  register_module("layers", layers);
}

std::pair<torch::Tensor, torch::Tensor> EncoderImpl::forward(torch::Tensor tokens, torch::Tensor rel,
                                                             const Batch& batch) {
  const int64_t A = batch.agent_mask.size(1), N = tokens.size(1);
  const int blocks = BlocksFor(cpu_workers_, tokens);
  for (size_t l = 0; l < layers->size(); ++l) {
    const int64_t rel_rows = l + 1 == layers->size() ? A : -1;  // the decoder reads agents' edges only
    auto* layer = layers->ptr(l)->as<FusionLayer>();
    // Token rows depend on each other only through the gathered F_j projection.
    const auto shared = layer->Prepare(tokens);
    const auto parts = RunRowBlocks(N, blocks, [&](int64_t, int64_t b, int64_t e) {
      return layer->ForwardRows(tokens, shared, rel, batch.edge_index, batch.edge_mask, b, e, rel_rows);
    });
    std::vector<torch::Tensor> x, r;
    for (const auto& [xp, rp] : parts) x.push_back(xp), r.push_back(rp);
    tokens = CatRows(x), rel = CatRows(r);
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
  if (o.output_distribution() == "gaussian_correlated") {
    corr_head = register_module("corr_head", Mlp(D, D, T));
    corr_head->ZeroOutput();  // rho = 0 at the start: the uncorrelated Gaussian
  }
}

NetOutput DecoderImpl::forward(const torch::Tensor& tokens, const torch::Tensor& rel, const Batch& batch) {
  const int64_t B = tokens.size(0), A = batch.agent_mask.size(1), E = batch.edge_index.size(2);
  const int64_t D = options_.hidden(), K = options_.modes(), T = options_.future_steps();
  const double ps = options_.position_scale_m();
  const int blocks = BlocksFor(cpu_workers_, tokens);
  const auto ego = tokens.select(1, 0).unsqueeze(1);                     // [B, 1, D]
  const auto hj = context_mlp->FirstLayerBlock(tokens, 0, /*with_bias=*/true);  // [B, N, D]
  std::vector<DecoderLayerImpl*> steps;
  for (const auto& layer : *layers) steps.push_back(layer->as<DecoderLayer>());
  const size_t L = steps.size();
  // Work on agent rows [b, e) (or on mode columns for the agent step) is split into CPU row
  // blocks; block i keeps its agents' context between the layers.
  std::vector<torch::Tensor> ctx(blocks), ctx_mask(blocks);
  auto q = CatRows(RunRowBlocks(A, blocks, [&](int64_t i, int64_t b, int64_t e) {
    const int64_t n = e - b;
    // Queries: anchor_k + MLP([F_agent, F_ego]). [B, n, K, D]
    const auto fa = tokens.narrow(1, b, n);
    auto qi = (options_.modality_queries() ? query_mlp(torch::cat({fa, ego.expand({B, n, D})}, -1)) : fa).unsqueeze(2) +
              anchors.view({1, 1, K, D});
    // Context of agent a: MLP([F_j, r_aj]) over its encoder neighbours j, the first layer
    // split as in the encoder (F_j projected per token, then gathered). [B*n, E, D]
    const auto h = context_mlp->FirstLayerBlock(rel.narrow(1, b, n), D, /*with_bias=*/false);  // [B, n, E, D]
    ctx[i] = context_mlp->Tail(h + GatherTokens(hj, batch.edge_index.narrow(1, b, n))).reshape({B * n, E, D});
    ctx_mask[i] = batch.edge_mask.narrow(1, b, n).reshape({B * n, E});
    return L > 0 ? steps[0]->ModeStep(qi) : qi;
  }));
  for (size_t l = 0; l < L; ++l) {
    q = CatRows(RunRowBlocks(K, blocks, [&](int64_t, int64_t b, int64_t e) {
          return steps[l]->AgentStep(q.narrow(2, b, e - b), batch.agent_mask);
        }), 2);
    q = CatRows(RunRowBlocks(A, blocks, [&](int64_t i, int64_t b, int64_t e) {
      auto qi = steps[l]->ContextStep(q.narrow(1, b, e - b), ctx[i], ctx_mask[i]);
      return l + 1 < L ? steps[l + 1]->ModeStep(qi) : qi;
    }));
  }

  NetOutput out;
  const auto heads = RunRowBlocks(A, blocks, [&](int64_t, int64_t b, int64_t e) {
    const auto qi = q.narrow(1, b, e - b);
    return std::pair{traj_head(qi), yaw_head(qi)};
  });
  std::vector<torch::Tensor> traj_blocks, yaw_blocks;
  for (const auto& [t, y] : heads) traj_blocks.push_back(t), yaw_blocks.push_back(y);
  auto traj = CatRows(traj_blocks).view({B, A, K, T, 4});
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
  if (corr_head) out.correlation = 0.95 * torch::tanh(corr_head(q));  // [B, A, K, T]
  auto yaw = CatRows(yaw_blocks).view({B, A, K, T, 2});
  out.yaw = torch::atan2(yaw.select(-1, 1), yaw.select(-1, 0) + 1e-6);
  if (!options_.agent_scores() && options_.mode_score() == "focal") {
    out.mode_logits = score_head(q.select(1, 0)).squeeze(-1);   // [B, K]: the focal's queries only
  } else {
    auto scores = score_head(q).squeeze(-1);                     // [B, A, K]
    if (options_.agent_scores()) out.agent_logits = scores;
    if (options_.mode_score() == "focal") {
      out.mode_logits = scores.select(1, 0);
    } else {
      auto w = batch.agent_mask.to(scores.dtype()).unsqueeze(-1);  // [B, A, 1]
      out.mode_logits = (scores * w).sum(1) / w.sum(1).clamp_min(1.0);  // [B, K]
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------
CogDriveNetImpl::CogDriveNetImpl(const CogDriveNetOptions& options) : options_(options) {
  embed = register_module("embed", TokenEmbedding(options));
  encoder = register_module("encoder", Encoder(options));
  decoder = register_module("decoder", Decoder(options));
}

void CogDriveNetImpl::SetCpuWorkers(int workers) {
  cpu_workers_ = std::max(1, workers);
  embed->cpu_workers_ = encoder->cpu_workers_ = decoder->cpu_workers_ = cpu_workers_;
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
