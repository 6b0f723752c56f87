// Tests of the LibTorch model (own binary cogdrive_model_tests; the main test binary is
// torch-free).
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <unistd.h>

#include <cmath>
#include <cstring>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <fstream>
#include <sstream>

#include "cogdrive/core/error.h"
#include "cogdrive/map/map.h"
#include "cogdrive/model/batch.h"
#include "cogdrive/model/checkpoint.h"
#include "cogdrive/model/config.h"
#include "cogdrive/model/loss.h"
#include "cogdrive/model/model_predictor.h"
#include "cogdrive/model/network.h"
#include "cogdrive/model/threads.h"
#include "cogdrive/train/train.h"
#include "../../train/src/feature_store.h"  // internal to cogdrive_train: its record format

namespace cogdrive::model {
namespace {

namespace fs = std::filesystem;

// A crossing: the focal drives east from x = -x0, a neighbour north from y = -y0, and
// `extra` followers behind the focal; two straight lanes. 10 observed + 20 future steps.
Scenario Crossing(double v_focal, double v_other, int extra = 0, double curve = 0.0) {
  Scenario s;
  s.id = "crossing";
  s.num_timesteps = 30;
  s.num_observed = 10;
  s.focal_track_id = "focal";
  auto add = [&](const std::string& id, double x, double y, double vx, double vy, double turn) {
    Track t;
    t.id = id;
    t.type = ObjectType::kVehicle;
    double heading = std::atan2(vy, vx), speed = std::hypot(vx, vy);
    for (int k = 0; k < s.num_timesteps; ++k) {
      AgentState st;
      st.valid = true;
      st.x = x;
      st.y = y;
      st.heading = heading;
      st.vx = speed * std::cos(heading);
      st.vy = speed * std::sin(heading);
      t.states.push_back(st);
      if (k >= s.num_observed) heading += turn;
      x += 0.1 * st.vx;
      y += 0.1 * st.vy;
    }
    s.tracks.push_back(t);
  };
  add("focal", -15, 0, v_focal, 0, curve);
  add("other", 0, -15, 0, v_other, 0);
  for (int i = 0; i < extra; ++i) add("f" + std::to_string(i), -25 - 8 * i, 0, v_focal, 0, 0);
  auto map = std::make_shared<Map>();
  LaneSegment east, north;
  east.id = 1;
  east.centerline = {{-60, 0}, {60, 0}};
  north.id = 2;
  north.centerline = {{0, -60}, {0, 60}};
  map->lane_segments = {east, north};
  s.map = map;
  return s;
}

ModelConfig TinyConfig() {
  nlohmann::json j = {
      {"features", {{"history_steps", 10}, {"future_steps", 20}, {"num_neighbors", 8},
                    {"lane_segment_length_m", 20.0}, {"lane_points", 6}}},
      {"model", {{"hidden", 32}, {"heads", 2}, {"encoder_layers", 1}, {"decoder_layers", 1}}}};
  return ParseModelConfig(j);
}

std::vector<features::SceneFeatures> Features(const std::vector<Scenario>& scenes, const ModelConfig& c) {
  std::vector<features::SceneFeatures> out;
  for (const auto& s : scenes) out.push_back(features::ExtractSceneFeatures(s, s.num_observed - 1, c.features));
  return out;
}

Batch MakeBatch(const std::vector<features::SceneFeatures>& f) {
  std::vector<const features::SceneFeatures*> p;
  for (const auto& x : f) p.push_back(&x);
  return Collate(p);
}

class ModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    SetComputeThreads(2);
    torch::manual_seed(7);
    dir_ = fs::temp_directory_path() / ("cogdrive_model_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

// The split first layer (per-token projections gathered along edges) is the concatenated
// edge MLP: reference MLP([F_i, F_j, r_ij]) built with torch::cat on every edge.
TEST_F(ModelTest, SplitEdgeMlpEqualsConcatenatedInput) {
  const int64_t B = 2, N = 7, E = 3, D = 8;
  Mlp mlp(3 * D, D, D);
  auto tokens = torch::randn({B, N, D});
  auto rel = torch::randn({B, N, E, D});
  auto index = torch::randint(0, N, {B, N, E}, torch::kInt64);
  auto gather = [&](const torch::Tensor& x) {  // x [B, N, D] -> [B, N, E, D]
    std::vector<torch::Tensor> rows;
    for (int64_t b = 0; b < B; ++b) rows.push_back(x[b].index_select(0, index[b].view({-1})).view({N, E, D}));
    return torch::stack(rows);
  };
  auto fi = tokens.unsqueeze(2).expand({B, N, E, D});
  auto reference = mlp->forward(torch::cat({fi, gather(tokens), rel}, -1));  // [B, N, E, D]
  auto split = mlp->Tail(mlp->FirstLayerBlock(rel, 2 * D, false) + gather(mlp->FirstLayerBlock(tokens, D, false)) +
                         mlp->FirstLayerBlock(tokens, 0, true).unsqueeze(2));
  EXPECT_TRUE(torch::allclose(split, reference, 1e-5, 1e-5)) << (split - reference).abs().max();
  // A linear map folded into fc2 (how the encoder feeds C_ij to the key / value projections
  // and the rel MLP) is that map applied to the MLP's output.
  auto w = torch::randn({5, D}), b = torch::randn({5});
  auto h = mlp->FirstLayerBlock(torch::cat({fi, gather(tokens), rel}, -1), 0, true);
  auto folded = mlp->FoldedLinear(mlp->Hidden(h), w, b);
  auto direct = torch::nn::functional::linear(reference, w, b);
  EXPECT_TRUE(torch::allclose(folded, direct, 1e-4, 1e-4)) << (folded - direct).abs().max();
}

// rel_rows only drops rows: the updated edges of the first R tokens are those of a full update.
TEST_F(ModelTest, FusionLayerRelRowsIsAPrefixOfTheFullUpdate) {
  const int64_t B = 2, N = 9, E = 4, D = 16, R = 3;
  FusionLayer layer(D, 2, 0.0);
  layer->eval();
  auto tokens = torch::randn({B, N, D});
  auto rel = torch::randn({B, N, E, D});
  auto index = torch::randint(0, N, {B, N, E}, torch::kInt64);
  auto mask = torch::rand({B, N, E}).gt(0.3);
  auto [x_full, rel_full] = layer->forward(tokens, rel, index, mask);
  auto [x_part, rel_part] = layer->forward(tokens, rel, index, mask, R);
  ASSERT_EQ(rel_part.sizes(), (std::vector<int64_t>{B, R, E, D}));
  EXPECT_TRUE(torch::equal(x_part, x_full));
  EXPECT_TRUE(torch::allclose(rel_part, rel_full.narrow(1, 0, R), 1e-6, 1e-6));
}

TEST_F(ModelTest, OutputShapesAndProbabilities) {
  const ModelConfig c = TinyConfig();
  CogDriveNet net(c.net);
  auto f = Features({Crossing(10, 5, 2)}, c);
  const Batch b = MakeBatch(f);
  const NetOutput out = net->forward(b);
  EXPECT_EQ(out.positions.sizes(), (std::vector<int64_t>{1, 4, 6, 20, 2}));
  EXPECT_EQ(out.yaw.sizes(), (std::vector<int64_t>{1, 4, 6, 20}));
  EXPECT_EQ(out.mode_logits.sizes(), (std::vector<int64_t>{1, 6}));
  EXPECT_TRUE(out.scales.gt(0).all().item<bool>());
  EXPECT_TRUE(torch::isfinite(out.positions).all().item<bool>());
  EXPECT_FALSE(out.agent_logits.defined());
  // Per-agent scores: [B, A, K], the focal's row is the joint score.
  ModelConfig ca = TinyConfig();
  ca.net.agent_scores(true);
  torch::manual_seed(7);
  CogDriveNet neta(ca.net);
  const NetOutput oa = neta->forward(b);
  ASSERT_TRUE(oa.agent_logits.defined());
  EXPECT_EQ(oa.agent_logits.sizes(), (std::vector<int64_t>{1, 4, 6}));
  EXPECT_TRUE(torch::equal(oa.agent_logits.select(1, 0), oa.mode_logits));
}

TEST_F(ModelTest, TinyModelOverfitsFewScenes) {
  const ModelConfig c = TinyConfig();
  CogDriveNet net(c.net);
  auto f = Features({Crossing(10, 5, 1), Crossing(5, 10, 0), Crossing(8, 8, 2, 0.03), Crossing(12, 4, 0, -0.03)}, c);
  const Batch b = MakeBatch(f);
  torch::optim::AdamW opt(net->parameters(), torch::optim::AdamWOptions(5e-3).weight_decay(0.0));
  double first_mse = 0, last_mse = 0, first_total = 0, last_total = 0, last_fde = 0;
  for (int it = 0; it < 120; ++it) {
    const LossTerms l = ComputeLoss(net->forward(b), b, c.loss);
    if (it == 0) first_mse = l.mse.item<double>(), first_total = l.total.item<double>();
    last_mse = l.mse.item<double>();
    last_total = l.total.item<double>();
    last_fde = l.min_fde.item<double>();
    opt.zero_grad();
    l.total.backward();
    torch::nn::utils::clip_grad_norm_(net->parameters(), 5.0);
    opt.step();
  }
  // The total includes a Laplace NLL (log-scale, may turn negative), so the 10x criterion is
  // checked on the regression MSE; the total must fall too.
  EXPECT_LT(last_mse, first_mse / 10) << first_mse << " -> " << last_mse;
  std::cout << "overfit: mse " << first_mse << " -> " << last_mse << ", total " << first_total << " -> "
            << last_total << ", minFDE " << last_fde << " m\n";
  EXPECT_LT(last_total, first_total - 1.0) << first_total << " -> " << last_total;
}

// Row-parallel CPU inference (SetCpuWorkers) computes the same function: two scenes of
// different sizes (padding), 2 + 2 layers, block counts that do and do not divide the rows
// (and one above the number of agents of the smaller scene).
TEST_F(ModelTest, RowParallelInferenceEqualsOneBlock) {
  ModelConfig c = TinyConfig();
  c.net.encoder_layers(2).decoder_layers(2);
  CogDriveNet net(c.net);
  net->eval();
  auto f = Features({Crossing(10, 5, 3), Crossing(8, 6, 0, 0.02)}, c);
  const Batch b = MakeBatch(f);
  torch::NoGradGuard no_grad;
  const NetOutput serial = net->forward(b);
  for (int workers : {2, 3, 7}) {
    net->SetCpuWorkers(workers);
    const NetOutput o = net->forward(b);
    EXPECT_TRUE(torch::allclose(o.positions, serial.positions, 1e-5, 1e-5)) << workers << " workers";
    EXPECT_TRUE(torch::allclose(o.scales, serial.scales, 1e-5, 1e-5)) << workers << " workers";
    // yaw = atan2: compared as an angle (a heading near pi may come out as -pi)
    const auto dyaw = torch::atan2(torch::sin(o.yaw - serial.yaw), torch::cos(o.yaw - serial.yaw)).abs().max();
    EXPECT_LT(dyaw.item<double>(), 1e-4) << workers << " workers";
    EXPECT_TRUE(torch::allclose(o.mode_logits, serial.mode_logits, 1e-5, 1e-5)) << workers << " workers";
  }
  net->SetCpuWorkers(1);
  EXPECT_TRUE(torch::equal(net->forward(b).positions, serial.positions));
}

TEST_F(ModelTest, SaveLoadGivesIdenticalOutputs) {
  ModelConfig c = TinyConfig();
  CogDriveNet net(c.net);
  net->eval();
  auto f = Features({Crossing(10, 5, 2)}, c);
  const Batch b = MakeBatch(f);
  const NetOutput a = net->forward(b);
  CheckpointState st;
  st.step = 42;
  st.config_json = ToJson(c).dump();
  const std::string path = (dir_ / "ckpt.pt").string();
  SaveCheckpoint(path, net, nullptr, st);
  LoadedModel loaded = LoadModel(path, torch::kCPU);
  EXPECT_EQ(loaded.state.step, 42);
  const NetOutput o = loaded.net->forward(b);
  EXPECT_TRUE(torch::equal(a.positions, o.positions));
  EXPECT_TRUE(torch::equal(a.mode_logits, o.mode_logits));
  EXPECT_TRUE(torch::equal(a.yaw, o.yaw));
  EXPECT_THROW(LoadModel((dir_ / "missing.pt").string(), torch::kCPU), Error);
}

TEST_F(ModelTest, PaddingDoesNotChangeRealTokens) {
  const ModelConfig c = TinyConfig();
  CogDriveNet net(c.net);
  net->eval();
  auto small = Features({Crossing(10, 5, 0)}, c);
  auto both = Features({Crossing(10, 5, 0), Crossing(7, 9, 4, 0.02)}, c);
  ASSERT_LT(both[0].num_agents, both[1].num_agents);
  const NetOutput alone = net->forward(MakeBatch(small));
  const NetOutput padded = net->forward(MakeBatch(both));
  const int64_t A = small[0].num_agents;
  auto p = padded.positions.select(0, 0).narrow(0, 0, A);
  EXPECT_TRUE(torch::allclose(alone.positions.select(0, 0), p, 1e-4, 1e-4))
      << (alone.positions.select(0, 0) - p).abs().max().item<double>();
  EXPECT_TRUE(torch::allclose(alone.mode_logits[0], padded.mode_logits[0], 1e-4, 1e-5));
  EXPECT_TRUE(torch::allclose(alone.scales.select(0, 0), padded.scales.select(0, 0).narrow(0, 0, A), 1e-4, 1e-5));
}

// The surrogate reproduces the label function's decisions on the two textbook crossings
// (core/interaction_mode.h): aggressive (focal first) and yield (neighbour first).
TEST_F(ModelTest, SoftInteractionModesMatchLabels) {
  auto line = [](double x0, double y0, double vx, double vy) {
    auto t = torch::zeros({1, 1, 41, 2});
    for (int k = 0; k <= 40; ++k) {
      t[0][0][k][0] = x0 + vx * 0.1 * k;
      t[0][0][k][1] = y0 + vy * 0.1 * k;
    }
    return t;
  };
  auto side = torch::full({1, 1}, -1.0);  // the neighbour starts on the focal's right
  auto aggressive = SoftInteractionModes(line(-20, 0, 10, 0), line(0, -20, 0, 5), side, 0.35, 0.1);
  auto yield = SoftInteractionModes(line(-20, 0, 5, 0), line(0, -20, 0, 10), side, 0.35, 0.1);
  auto neutral = SoftInteractionModes(line(-20, 0, 10, 0), line(-20, -4, 10, 0), side, 0.35, 0.1);
  EXPECT_GT(aggressive[0][0][2].item<double>(), 0.99);  // P(+1)
  EXPECT_GT(yield[0][0][0].item<double>(), 0.99);       // P(-1)
  // Side by side (dtheta = 0): P(0) = 1 - 2 sigmoid(-0.35 / 0.1) = 0.941.
  EXPECT_NEAR(neutral[0][0][1].item<double>(), 0.941, 0.001);
  EXPECT_NEAR(yield.sum().item<double>(), 1.0, 1e-6);
  // Differentiable: a gradient flows to the neighbour's path.
  auto n = line(0, -20, 0, 7).requires_grad_(true);
  auto p = SoftInteractionModes(line(-20, 0, 7, 0), n, side, 0.35, 0.1);
  (-p.select(-1, 2).log()).sum().backward();
  EXPECT_GT(n.grad().abs().sum().item<double>(), 0.0);
}

// Winner-takes-all is focal-centred: three agents, two joint modes, all at rest in their
// own frames with ground-truth endpoints (10, 0). Mode 0 ends the focal 4 m off and both
// others exactly; mode 1 ends the focal exactly and both others 3 m off. The joint-mean
// winner (-1) picks mode 0 (mean FDE 1.33 vs 2 m); the focal-centred one picks mode 1
// (4 + w * 0 = 4 vs 0 + w * 3 = 0.3 with w = 0.1), and so does w = 1 (4 vs 3).
TEST_F(ModelTest, WinnerIsFocalCentred) {
  const int64_t B = 1, A = 3, K = 2, T = 5;
  Batch b;
  b.agent_mask = torch::ones({B, A}, torch::kBool);
  b.agent_pose = torch::zeros({B, A, 3});
  b.future = torch::zeros({B, A, T, 3});
  for (int t = 0; t < T; ++t) b.future.select(2, t).select(-1, 0).fill_(2.0 * (t + 1));  // ends at x = 10
  b.future_valid = torch::ones({B, A, T}, torch::kBool);
  b.neighbor_index = torch::zeros({B, 0}, torch::kInt64);
  b.neighbor_mode = torch::zeros({B, 0}, torch::kInt64);
  b.neighbor_side = torch::zeros({B, 0});
  b.neighbor_mask = torch::zeros({B, 0}, torch::kBool);
  NetOutput out;
  out.positions = b.future.narrow(-1, 0, 2).unsqueeze(2).repeat({1, 1, K, 1, 1}).clone();  // [B, A, K, T, 2]
  out.positions.select(2, 0).select(1, 0).select(-1, 1).add_(4.0);   // mode 0: focal 4 m off
  out.positions.select(2, 1).narrow(1, 1, 2).select(-1, 1).add_(3.0);  // mode 1: others 3 m off
  out.scales = torch::ones({B, A, K, T, 2});
  out.yaw = torch::zeros({B, A, K, T});
  out.mode_logits = torch::zeros({B, K});
  LossOptions opt;
  EXPECT_EQ(ComputeLoss(out, b, opt.winner_others_weight(0.1)).winner.item<int64_t>(), 1);
  EXPECT_EQ(ComputeLoss(out, b, opt.winner_others_weight(1.0)).winner.item<int64_t>(), 1);
  const LossTerms joint = ComputeLoss(out, b, opt.winner_others_weight(-1.0));
  EXPECT_EQ(joint.winner.item<int64_t>(), 0);
  // The focal's best-of-K FDE is the focal's own minimum (0 m, mode 1), not the winner's.
  EXPECT_NEAR(joint.focal_min_fde.item<double>(), 0.0, 1e-6);
  // focal_weight adds the focal's own term: its MSE (4 m off at every step, in units of
  // 10 m, over 2 axes: 0.16 / 2 = 0.08) on top of the all-agent mean (0.08 / 3).
  const LossTerms f0 = ComputeLoss(out, b, opt.winner_others_weight(-1.0).focal_weight(0.0));
  const LossTerms f2 = ComputeLoss(out, b, opt.winner_others_weight(-1.0).focal_weight(2.0));
  EXPECT_NEAR(f0.mse.item<double>(), 0.08 / 3, 1e-6);
  EXPECT_NEAR(f2.mse.item<double>(), 0.08 / 3 + 2.0 * 0.08, 1e-6);
}

// A batch of one scene with A agents, every future step valid, no labelled neighbours.
Batch HandBatch(int64_t A, int64_t T) {
  Batch b;
  b.agent_mask = torch::ones({1, A}, torch::kBool);
  b.agent_pose = torch::zeros({1, A, 3});
  b.future = torch::zeros({1, A, T, 3});
  b.future_valid = torch::ones({1, A, T}, torch::kBool);
  b.neighbor_index = torch::zeros({1, 0}, torch::kInt64);
  b.neighbor_mode = torch::zeros({1, 0}, torch::kInt64);
  b.neighbor_side = torch::zeros({1, 0});
  b.neighbor_mask = torch::zeros({1, 0}, torch::kBool);
  return b;
}

// Lcls by hand. K = 3 modes with probabilities (0.5, 0.3, 0.2); mode 1 is the only exact one,
// so it wins. On probabilities (margin 0.2): hinge terms max(0, 0.2 + 0.5 - 0.3) = 0.4 and
// max(0, 0.2 + 0.2 - 0.3) = 0.1, mean over the K - 1 = 2 losers 0.25; + the cross-entropy
// -ln 0.3 = 1.203973 at weight 1. On logits s = ln p: 0.2 + ln(0.5/0.3) = 0.710826 and
// max(0, 0.2 + ln(0.2/0.3)) = 0, mean 0.355413.
TEST_F(ModelTest, ClsLossMatchesHandComputedValues) {
  const int64_t K = 3, T = 4;
  Batch b = HandBatch(1, T);
  NetOutput out;
  out.positions = torch::ones({1, 1, K, T, 2});
  out.positions.select(2, 1).zero_();  // mode 1 = the ground truth (0, 0)
  out.scales = torch::ones({1, 1, K, T, 2});
  out.yaw = torch::zeros({1, 1, K, T});
  out.mode_logits = torch::tensor({0.5, 0.3, 0.2}).log().view({1, K});
  LossOptions opt;
  const LossTerms p = ComputeLoss(out, b, opt);
  EXPECT_EQ(p.winner.item<int64_t>(), 1);
  EXPECT_NEAR(p.cls.item<double>(), 0.25, 1e-6);
  EXPECT_NEAR(ComputeLoss(out, b, LossOptions().cls_ce_weight(1.0)).cls.item<double>(), 0.25 + 1.203973, 1e-5);
  EXPECT_NEAR(ComputeLoss(out, b, LossOptions().cls_hinge("logit")).cls.item<double>(), 0.355413, 1e-5);
  // total = reg + 0.2 cls + 0.01 mode (no labelled neighbours: mode = 0).
  EXPECT_NEAR(p.total.item<double>(), p.reg.item<double>() + 0.2 * 0.25, 1e-6);
  std::string why;
  EXPECT_FALSE(LossOptions().cls_hinge("softmax").IsValid(&why));
  EXPECT_NE(why.find("cls_hinge"), std::string::npos);
}

// Marginal winners and per-agent scores by hand. Two agents, K = 2, T = 1, focal_weight 0.
// Focal: mode 0 exact, mode 1 3 m off; the other agent: mode 0 4 m off, mode 1 exact. Joint
// winner k* = argmin (FDE_focal + 0.1 FDE_other) = argmin (0.4, 3.0) = mode 0.
//   others_winner "joint": the other regresses mode 0, MSE = (0 + 0.5 (4 / 10)^2) / 2 = 0.04;
//   "own": it regresses its own best mode 1, MSE = 0.
// Lcls: joint probabilities (0.6, 0.4), hinge max(0, 0.2 + 0.4 - 0.6) = 0; the other agent's
// own scores (0.75, 0.25) with own best mode 1 add -ln 0.25 = 1.386294 (agent_cls_weight 1).
TEST_F(ModelTest, OwnWinnersAndAgentScoresMatchHandComputedValues) {
  const int64_t A = 2, K = 2, T = 1;
  Batch b = HandBatch(A, T);
  NetOutput out;
  out.positions = torch::zeros({1, A, K, T, 2});
  out.positions[0][0][1][0][0] = 3.0;
  out.positions[0][1][0][0][0] = 4.0;
  out.scales = torch::ones({1, A, K, T, 2});
  out.yaw = torch::zeros({1, A, K, T});
  out.mode_logits = torch::tensor({0.6, 0.4}).log().view({1, K});
  const LossOptions base = LossOptions().focal_weight(0.0);
  const LossTerms joint = ComputeLoss(out, b, base);
  EXPECT_EQ(joint.winner.item<int64_t>(), 0);
  EXPECT_NEAR(joint.mse.item<double>(), 0.04, 1e-6);
  EXPECT_NEAR(joint.cls.item<double>(), 0.0, 1e-6);
  const LossTerms own = ComputeLoss(out, b, LossOptions(base).others_winner("own"));
  EXPECT_EQ(own.agent_winner[0][0].item<int64_t>(), 0);
  EXPECT_EQ(own.agent_winner[0][1].item<int64_t>(), 1);
  EXPECT_NEAR(own.mse.item<double>(), 0.0, 1e-6);
  out.agent_logits = torch::tensor({0.6, 0.4, 0.75, 0.25}).log().view({1, A, K});
  EXPECT_NEAR(ComputeLoss(out, b, base).cls.item<double>(), 1.386294, 1e-5);
  EXPECT_NEAR(ComputeLoss(out, b, LossOptions(base).agent_cls_weight(0.5)).cls.item<double>(), 0.693147, 1e-5);
  std::string why;
  EXPECT_FALSE(LossOptions().others_winner("mine").IsValid(&why));
  EXPECT_NE(why.find("others_winner"), std::string::npos);
}

// Lreg's parts by hand, one agent, one mode, T = 2, focal_weight 0 so that R is the plain
// mean over steps. Errors (1, 0) m and (0, 2) m, Laplace scales b = 1 and b = 2 m, predicted
// yaw pi/3 and 0 against 0:
//   MSE = mean_t 0.5 * |e / 10 m|^2 = (0.005 + 0.02) / 2 = 0.0125
//   NLL = mean_t 0.5 * sum_axes (ln 2b + |e| / b) = (0.5 (2 ln 2 + 1) + 0.5 (2 ln 4 + 1)) / 2
//       = 0.5 (ln 2 + ln 4 + 1) = 1.539721
//   yaw = mean_t (1 - cos dyaw) / 2 = (0.25 + 0) / 2 = 0.125
TEST_F(ModelTest, RegressionTermsMatchHandComputedValues) {
  const int64_t T = 2;
  Batch b = HandBatch(1, T);
  NetOutput out;
  out.positions = torch::zeros({1, 1, 1, T, 2});
  out.positions[0][0][0][0][0] = 1.0;
  out.positions[0][0][0][1][1] = 2.0;
  out.scales = torch::ones({1, 1, 1, T, 2});
  out.scales.select(3, 1).fill_(2.0);
  out.yaw = torch::zeros({1, 1, 1, T});
  out.yaw[0][0][0][0] = M_PI / 3;
  out.mode_logits = torch::zeros({1, 1});
  const LossTerms l = ComputeLoss(out, b, LossOptions().focal_weight(0.0));
  EXPECT_NEAR(l.mse.item<double>(), 0.0125, 1e-6);
  EXPECT_NEAR(l.nll.item<double>(), 1.539721, 1e-5);
  EXPECT_NEAR(l.yaw.item<double>(), 0.125, 1e-6);
  EXPECT_NEAR(l.reg.item<double>(), 0.0125 + 1.539721 + 0.125, 1e-5);
  // The focal's own term doubles each part at focal_weight 1 (the focal is the only agent).
  EXPECT_NEAR(ComputeLoss(out, b, LossOptions().focal_weight(1.0)).yaw.item<double>(), 0.25, 1e-6);
  // Gaussian NLL with sigma = the same scales: mean_t 0.5 * sum_axes (ln sigma + e^2 / (2 sigma^2)
  // + ln sqrt(2 pi)) = (0.5 (0.5 + 2 c) + 0.5 (2 ln 2 + 0.5 + 2 c)) / 2 = 1.515512, c = 0.918939.
  EXPECT_NEAR(ComputeLoss(out, b, LossOptions().focal_weight(0.0).nll("gaussian")).nll.item<double>(), 1.515512, 1e-5);
  // The correlated Gaussian, per step 0.5 (ln sx + ln sy + 0.5 ln(1 - rho^2) + (zx^2 + zy^2 -
  // 2 rho zx zy) / (2 (1 - rho^2)) + 2 c), z = e / sigma. With rho = 0 it is the Gaussian's.
  // With the second error (2, 2) (z = (1, 1) at sigma 2) and rho = 0.5, -0.5:
  //   step 0: 0.5 (0.5 ln 0.75 + 1 / 1.5 + 2 c) = 1.180351
  //   step 1: 0.5 (2 ln 2 + 0.5 ln 0.75 + 3 / 1.5 + 2 c) = 2.540165 (the cross term counts)
  const LossOptions corr = LossOptions().focal_weight(0.0).nll("gaussian_correlated");
  out.correlation = torch::zeros({1, 1, 1, T});
  EXPECT_NEAR(ComputeLoss(out, b, corr).nll.item<double>(), 1.515512, 1e-5);
  out.positions[0][0][0][1][0] = 2.0;
  out.correlation[0][0][0][0] = 0.5;
  out.correlation[0][0][0][1] = -0.5;
  EXPECT_NEAR(ComputeLoss(out, b, corr).nll.item<double>(), (1.180351 + 2.540165) / 2, 1e-5);
  out.correlation = torch::Tensor();
  EXPECT_THROW(ComputeLoss(out, b, corr), std::invalid_argument);
}

// Lmode by hand. The focal stays at the origin; the neighbour (pose (10, 0), heading pi/2)
// drives along the circle of radius 10: the bearing focal -> neighbour turns by 0.2 rad per
// step, dtheta = 0.4 rad over T = 2 steps. Side +1, threshold 0.35, tau 0.1:
//   P(+1) = sigmoid((0.4 - 0.35) / 0.1) = sigmoid(0.5) = 0.622459
//   P(-1) = sigmoid((-0.4 - 0.35) / 0.1) = sigmoid(-7.5) = 0.000553
//   P(0) = 1 - P(+1) - P(-1) = 0.376988
// Label +1: Lmode = -ln 0.622459 = 0.474077; label 0: -ln 0.376988 = 0.975542.
TEST_F(ModelTest, ModeLossMatchesHandComputedValues) {
  const int64_t T = 2;
  Batch b = HandBatch(2, T);
  b.agent_pose[0][1][0] = 10.0;
  b.agent_pose[0][1][2] = M_PI / 2;
  b.neighbor_index = torch::ones({1, 1}, torch::kInt64);
  b.neighbor_mode = torch::ones({1, 1}, torch::kInt64);
  b.neighbor_side = torch::ones({1, 1});
  b.neighbor_mask = torch::ones({1, 1}, torch::kBool);
  NetOutput out;
  out.positions = torch::zeros({1, 2, 1, T, 2});
  for (int t = 0; t < T; ++t) {
    // World (10 cos a, 10 sin a) in the neighbour's frame (origin (10, 0), x axis north):
    // local = (y_w, 10 - x_w).
    const double a = 0.2 * (t + 1);
    out.positions[0][1][0][t][0] = 10.0 * std::sin(a);
    out.positions[0][1][0][t][1] = 10.0 - 10.0 * std::cos(a);
  }
  out.scales = torch::ones({1, 2, 1, T, 2});
  out.yaw = torch::zeros({1, 2, 1, T});
  out.mode_logits = torch::zeros({1, 1});
  LossOptions opt;
  opt.mode_threshold_rad(0.35).mode_temperature_rad(0.1);
  EXPECT_NEAR(ComputeLoss(out, b, opt).mode.item<double>(), 0.474077, 1e-5);
  b.neighbor_mode.fill_(0);
  EXPECT_NEAR(ComputeLoss(out, b, opt).mode.item<double>(), 0.975542, 1e-5);
}

TEST_F(ModelTest, ConfigErrorNamesTheKey) {
  auto message = [](const nlohmann::json& j) -> std::string {
    try {
      ParseModelConfig(j);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_EQ(message({{"model", {{"heads", 3}}}}).rfind("model.heads:", 0), 0u) << message({{"model", {{"heads", 3}}}});
  EXPECT_EQ(message({{"model", {{"hiden", 64}}}}).rfind("model.hiden: unknown key", 0), 0u);
  EXPECT_EQ(message({{"features", {{"max_agents", "many"}}}}).rfind("features.max_agents:", 0), 0u);
  EXPECT_EQ(message({{"features", {{"interaction", {{"threshold_rad", -1.0}}}}}}).rfind("features.interaction.threshold_rad:", 0), 0u);
  EXPECT_EQ(message({{"loss", {{"mode_temperature_rad", 0.0}}}}).rfind("loss.mode_temperature_rad:", 0), 0u);
  EXPECT_EQ(message({{"model", {{"future_steps", 30}}}}).rfind("model.future_steps:", 0), 0u);
  // The training config: its own sections.
  const std::string path = (dir_ / "bad.json").string();
  train::TrainCommandOptions opt;
  opt.config_path = path;
  auto train_message = [&](const char* config) -> std::string {
    std::ofstream(path) << config;
    std::ostringstream log;
    try {
      train::RunTraining(opt, log);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "no error";
  };
  for (const auto& [config, key] : std::vector<std::pair<const char*, const char*>>{
           {R"({"data": {"train": "nowhere"}, "optim": {"lr": -1.0}})", "optim.lr:"},
           {R"({"data": {"train": "nowhere"}, "trian": {}})", "trian: unknown key"},
           {R"({"data": {"train": "nowhere", "rare_repeat": 0}})", "data.rare_repeat:"}}) {
    const std::string m = train_message(config);
    EXPECT_EQ(m.rfind(key, 0), 0u) << m;
  }
}

TEST_F(ModelTest, DeviceCudaFailsClearlyWithoutCuda) {
  if (torch::cuda::is_available()) GTEST_SKIP() << "CUDA available";
  try {
    ResolveDevice("cuda");
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("CUDA is not available"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ResolveDevice("tpu"), ConfigError);
}

TEST_F(ModelTest, PredictorGivesJointForecastInMapFrame) {
  ModelConfig c = TinyConfig();
  CogDriveNet net(c.net);
  CheckpointState st;
  st.config_json = ToJson(c).dump();
  const std::string path = (dir_ / "p.pt").string();
  SaveCheckpoint(path, net, nullptr, st);
  ModelPredictor predictor({path, "cpu", 0});
  Scenario s = Crossing(10, 5, 1);
  s.tracks[2].states[9].valid = false;  // seen before the current step only: baseline fallback
  s.tracks[1].type = ObjectType::kPedestrian;  // no size in the data (as AV2): the type's box
  s.tracks[1].length_m.reset();
  s.tracks[1].width_m.reset();
  predict::PredictionRequest req{&s, 9, {}, 15};
  JointForecast f = predictor.Predict(req);
  EXPECT_EQ(f.NumModes(), 6);
  // Every forecast box is the one the checks use (core AgentBoxSize).
  for (const AgentForecastTrack& a : f.agents) {
    const BoxSize box = AgentBoxSize(*s.FindTrack(a.id));
    EXPECT_EQ(a.length_m, box.length_m) << a.id;
    EXPECT_EQ(a.width_m, box.width_m) << a.id;
  }
  EXPECT_EQ(f.agents[1].id, s.tracks[1].id);
  EXPECT_EQ(f.agents[1].length_m, 0.7);
  EXPECT_EQ(f.NumSteps(), 15);
  EXPECT_EQ(f.agents.size(), 2u);  // the tracks valid at step 9
  double sum = 0;
  for (double p : f.mode_probabilities) sum += p;
  EXPECT_NEAR(sum, 1.0, 1e-6);
  // Untrained, yet in the map frame: the focal's forecast starts near its position.
  EXPECT_LT(std::hypot(f.agents[0].modes[0][0].x - s.tracks[0].states[9].x,
                       f.agents[0].modes[0][0].y - s.tracks[0].states[9].y), 30.0);
  req.track_ids = {"focal", "f0"};
  f = predictor.Predict(req);
  ASSERT_EQ(f.agents.size(), 2u);
  EXPECT_EQ(f.agents[1].modes.size(), 6u);
  req.horizon_steps = 21;
  EXPECT_THROW(predictor.Predict(req), Error);
  for (const auto& a : f.agents) EXPECT_TRUE(a.mode_probabilities.empty());  // joint only

  // With per-agent scores every model-forecast agent carries its own probabilities; the
  // focal's are the joint ones.
  c.net.agent_scores(true);
  CogDriveNet neta(c.net);
  st.config_json = ToJson(c).dump();
  const std::string path_a = (dir_ / "pa.pt").string();
  SaveCheckpoint(path_a, neta, nullptr, st);
  ModelPredictor pa({path_a, "cpu", 0});
  req.horizon_steps = 15;
  req.track_ids = {"focal", "other", "f0"};
  f = pa.Predict(req);
  std::string why;
  EXPECT_TRUE(f.IsValid(&why)) << why;
  ASSERT_EQ(f.agents.size(), 3u);
  for (const auto& a : f.agents) ASSERT_EQ(a.mode_probabilities.size(), 6u) << a.id;
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(f.agents[0].mode_probabilities[k], f.mode_probabilities[k], 1e-9);
  // Rank-aligned: mode k is every agent's k-th most probable own mode.
  for (const auto& a : f.agents)
    EXPECT_TRUE(std::is_sorted(a.mode_probabilities.rbegin(), a.mode_probabilities.rend())) << a.id;
  EXPECT_NE(f.agents[0].mode_probabilities, f.agents[1].mode_probabilities);
  // f0 is not valid at the current step: K copies of one baseline future, all on mode 0.
  EXPECT_EQ(f.agents[2].mode_probabilities, (std::vector<double>{1, 0, 0, 0, 0, 0}));
  f.agents[1].mode_probabilities.pop_back();
  EXPECT_FALSE(f.IsValid(&why));
  EXPECT_NE(why.find("agents[1].mode_probabilities"), std::string::npos) << why;
}

// A checkpoint of an untrained tiny network (modality queries on or off; its output
// distribution; "gaussian_correlated" with a random correlation head, not the zero start).
std::string TinyCheckpoint(const fs::path& dir, bool modality_queries, const std::string& distribution = "laplace") {
  ModelConfig c = TinyConfig();
  c.net.modality_queries(modality_queries);
  c.net.output_distribution(distribution);
  torch::manual_seed(3);
  CogDriveNet net(c.net);
  if (distribution == "gaussian_correlated") {
    torch::NoGradGuard no_grad;
    for (auto& p : net->named_parameters())
      if (p.key().rfind("decoder.corr_head.fc2", 0) == 0) p.value().normal_(0.0, 0.5);
  }
  CheckpointState st;
  st.config_json = ToJson(c).dump();
  const std::string path = (dir / ((modality_queries ? "q_" : "noq_") + distribution + ".pt")).string();
  SaveCheckpoint(path, net, nullptr, st);
  return path;
}

// The scenario rotated by th (rad) about the origin, then moved by shift (m): tracks
// (positions, headings, velocities) and lane centrelines.
Scenario Moved(const Scenario& a, double th, Vec2 shift) {
  const double c = std::cos(th), s = std::sin(th);
  auto move = [&](Vec2 p) { return Vec2{c * p.x - s * p.y + shift.x, s * p.x + c * p.y + shift.y}; };
  Scenario b = a;
  for (auto& track : b.tracks)
    for (auto& st : track.states) {
      const Vec2 p = move({st.x, st.y});
      st.x = p.x, st.y = p.y;
      st.heading = WrapAngle(st.heading + th);
      const double vx = st.vx, vy = st.vy;
      st.vx = c * vx - s * vy, st.vy = s * vx + c * vy;
    }
  auto map = std::make_shared<Map>(*a.map);
  for (auto& lane : map->lane_segments)
    for (auto& p : lane.centerline) p = move(p);
  b.map = map;
  return b;
}

// The whole forward pass is invariant to where the scene lies: the same scene rotated by
// 0.7 rad and moved by (123, -45) m gives the same forecasts, rotated and moved alike, and the
// same probabilities.
TEST_F(ModelTest, ForwardPassIsInvariantToRotationAndTranslation) {
  ModelPredictor predictor({TinyCheckpoint(dir_, true), "cpu", 0});
  const Scenario a = Crossing(10, 5, 2, 0.02);
  const double th = 0.7, c = std::cos(th), s = std::sin(th);
  const Vec2 shift{123.0, -45.0};
  auto move = [&](Vec2 p) { return Vec2{c * p.x - s * p.y + shift.x, s * p.x + c * p.y + shift.y}; };
  const Scenario b = Moved(a, th, shift);
  const JointForecast fa = predictor.Predict({&a, 9, {}, 20});
  const JointForecast fb = predictor.Predict({&b, 9, {}, 20});
  ASSERT_EQ(fa.agents.size(), fb.agents.size());
  for (int k = 0; k < fa.NumModes(); ++k) EXPECT_NEAR(fa.mode_probabilities[k], fb.mode_probabilities[k], 1e-4);
  double worst = 0;
  for (size_t i = 0; i < fa.agents.size(); ++i)
    for (int k = 0; k < fa.NumModes(); ++k)
      for (int t = 0; t < fa.NumSteps(); ++t) {
        const auto& x = fa.agents[i].modes[k][t];
        const auto& y = fb.agents[i].modes[k][t];
        worst = std::max(worst, Distance(move({x.x, x.y}), {y.x, y.y}));
        EXPECT_NEAR(x.cov_xx + x.cov_yy, y.cov_xx + y.cov_yy, 1e-3 * (1 + x.cov_xx + x.cov_yy));  // trace is invariant
      }
  EXPECT_LT(worst, 2e-3) << "m";
}

// The correlated Gaussian's covariance is rotated whole into the map frame: the same scene
// rotated by 0.7 rad gives R Sigma R' (the cross term included), and the correlation is not 0.
TEST_F(ModelTest, TheCorrelatedCovarianceRotatesWithTheScene) {
  ModelPredictor predictor({TinyCheckpoint(dir_, true, "gaussian_correlated"), "cpu", 0});
  const Scenario a = Crossing(10, 5, 2, 0.02);
  const double th = 0.7, c = std::cos(th), s = std::sin(th);
  const Scenario b = Moved(a, th, {0.0, 0.0});
  const JointForecast fa = predictor.Predict({&a, 9, {}, 20});
  const JointForecast fb = predictor.Predict({&b, 9, {}, 20});
  ASSERT_EQ(fa.agents.size(), fb.agents.size());
  double largest_rho = 0.0;
  for (size_t i = 0; i < fa.agents.size(); ++i)
    for (int k = 0; k < fa.NumModes(); ++k)
      for (int t = 0; t < fa.NumSteps(); ++t) {
        const auto& x = fa.agents[i].modes[k][t];
        const auto& y = fb.agents[i].modes[k][t];
        // R Sigma_a R'
        const double xx = c * c * x.cov_xx - 2 * c * s * x.cov_xy + s * s * x.cov_yy;
        const double xy = c * s * (x.cov_xx - x.cov_yy) + (c * c - s * s) * x.cov_xy;
        const double yy = s * s * x.cov_xx + 2 * c * s * x.cov_xy + c * c * x.cov_yy;
        const double tol = 2e-3 * (1 + x.cov_xx + x.cov_yy);
        EXPECT_NEAR(y.cov_xx, xx, tol);
        EXPECT_NEAR(y.cov_xy, xy, tol);
        EXPECT_NEAR(y.cov_yy, yy, tol);
        // Positive definite, and how correlated.
        const double det = x.cov_xx * x.cov_yy - x.cov_xy * x.cov_xy;
        EXPECT_GT(det, 0.0);
        largest_rho = std::max(largest_rho, std::abs(x.cov_xy) / std::sqrt(x.cov_xx * x.cov_yy));
      }
  EXPECT_GT(largest_rho, 0.1);
}

// The warm-up at load (ModelPredictorOptions::warm_up) leaves no trace in the forecasts: the
// same scene gives the same forecasts, bit for bit, with it and without it, on one row block
// and on two.
TEST_F(ModelTest, WarmUpLeavesTheForecastsAsTheyWere) {
  const std::string checkpoint = TinyCheckpoint(dir_, true);
  const Scenario s = Crossing(10, 5, 2, 0.02);
  for (int threads : {0, 2}) {
    ModelPredictor cold({checkpoint, "cpu", threads, false}), warm({checkpoint, "cpu", threads, true});
    const JointForecast a = cold.Predict({&s, 9, {}, 20}), b = warm.Predict({&s, 9, {}, 20});
    ASSERT_EQ(a.agents.size(), b.agents.size());
    ASSERT_EQ(a.NumModes(), b.NumModes());
    for (int k = 0; k < a.NumModes(); ++k) EXPECT_EQ(a.mode_probabilities[k], b.mode_probabilities[k]);
    for (size_t i = 0; i < a.agents.size(); ++i)
      for (int k = 0; k < a.NumModes(); ++k)
        for (int t = 0; t < a.NumSteps(); ++t) {
          const ForecastState &x = a.agents[i].modes[k][t], &y = b.agents[i].modes[k][t];
          ASSERT_EQ(x.x, y.x) << threads << " " << i << " " << k << " " << t;
          ASSERT_EQ(x.y, y.y);
          ASSERT_EQ(x.heading, y.heading);
          ASSERT_EQ(x.cov_xx, y.cov_xx);
        }
  }
}

// The modality queries are conditioned on the planning ego: the same scene forecast for two
// different egos gives different futures of a neighbour of both. Without modality queries
// (the ablation) the neighbour's futures do not depend on the ego: the difference comes
// from the conditioning, not from the crop or the token order.
TEST_F(ModelTest, TwoEgosGiveDifferentNeighbourForecasts) {
  const Scenario s = Crossing(10, 5, 1);
  auto neighbour_gap = [&](const std::string& checkpoint) {
    ModelPredictor predictor({checkpoint, "cpu", 0});
    predict::PredictionRequest r{&s, 9, {"f0"}, 20};
    r.ego_id = "focal";
    const JointForecast x = predictor.Predict(r);
    r.ego_id = "other";
    const JointForecast y = predictor.Predict(r);
    double gap = 0;
    for (int k = 0; k < x.NumModes(); ++k)
      for (int t = 0; t < x.NumSteps(); ++t)
        gap = std::max(gap, std::hypot(x.agents[0].modes[k][t].x - y.agents[0].modes[k][t].x,
                                       x.agents[0].modes[k][t].y - y.agents[0].modes[k][t].y));
    return gap;
  };
  EXPECT_GT(neighbour_gap(TinyCheckpoint(dir_, true)), 0.05);
  EXPECT_LT(neighbour_gap(TinyCheckpoint(dir_, false)), 2e-3);
  // An ego that is not in the scene is an error naming it.
  ModelPredictor predictor({TinyCheckpoint(dir_, true), "cpu", 0});
  predict::PredictionRequest r{&s, 9, {}, 20};
  r.ego_id = "nobody";
  try {
    predictor.Predict(r);
    FAIL() << "expected Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("nobody"), std::string::npos) << e.what();
  }
}

// `cogdrive train` end to end on the shared AV2 scenes: checkpoints, log, picture, resume.
TEST_F(ModelTest, TrainWritesRunFolderAndResumes) {
  const char* shared = std::getenv("COGDRIVE_SHARED_DATA");  // set by ctest
  const std::string data = std::string(shared ? shared : "../shared/data") + "/av2";
  if (!fs::exists(data)) GTEST_SKIP() << "no shared data at " << data;
  const std::string config = (dir_ / "train.json").string();
  const std::string out = (dir_ / "run").string();
  auto write = [&](int steps) {
    std::ofstream(config) << R"({"features": {"max_agents": 16, "max_lanes": 32, "num_neighbors": 8},
      "model": {"hidden": 16, "heads": 2, "encoder_layers": 1, "decoder_layers": 1},
      "data": {"train": ")" << data << R"("}, "optim": {"warmup_steps": 2},
      "train": {"out_dir": ")" << out << R"(", "steps": )" << steps
                          << R"(, "batch_size": 2, "checkpoint_every": 2, "log_every": 1, "seed": 3}})";
  };
  write(2);
  train::TrainCommandOptions opt;
  opt.config_path = config;
  opt.threads = 2;
  std::ostringstream log;
  train::TrainSummary s = train::RunTraining(opt, log);
  EXPECT_EQ(s.last_step, 2);
  for (const char* name : {"checkpoint.pt", "log.jsonl", "loss_curves.png", "config.resolved.json"})
    EXPECT_TRUE(fs::exists(fs::path(out) / name)) << name;
  write(3);
  opt.resume = true;
  s = train::RunTraining(opt, log);
  EXPECT_EQ(s.first_step, 2);
  EXPECT_EQ(s.last_step, 3);
  std::ifstream in(fs::path(out) / "log.jsonl");
  int lines = 0;
  for (std::string line; std::getline(in, line);) ++lines;
  EXPECT_EQ(lines, 3) << log.str();
  EXPECT_EQ(LoadModel(s.checkpoint_path, torch::kCPU).state.step, 3);
  // --until-step stops inside the schedule (with a checkpoint there); a resume finishes it.
  write(6);
  opt.until_step = 4;
  s = train::RunTraining(opt, log);
  EXPECT_EQ(s.last_step, 4);
  EXPECT_EQ(LoadModel(s.checkpoint_path, torch::kCPU).state.step, 4);
  opt.until_step = 0;
  s = train::RunTraining(opt, log);
  EXPECT_EQ(s.first_step, 4);
  EXPECT_EQ(s.last_step, 6);
}

// A scene's features through the feature file's encoding come back field for field, and
// the batch made from them is the same tensor for tensor; damaged bytes are an Error.
TEST_F(ModelTest, FeatureRecordsRoundTrip) {
  const ModelConfig c = TinyConfig();
  const auto f = Features({Crossing(10, 5, 2)}, c);
  const std::string bytes = train::EncodeFeatures(f[0]);
  const features::SceneFeatures g = train::DecodeFeatures(bytes, "test");
  EXPECT_EQ(g.scenario_id, f[0].scenario_id);
  EXPECT_EQ(g.agent_ids, f[0].agent_ids);
  EXPECT_EQ(g.agent_history, f[0].agent_history);
  EXPECT_EQ(g.lane_features, f[0].lane_features);
  EXPECT_EQ(g.edge_index, f[0].edge_index);
  EXPECT_EQ(g.future_valid, f[0].future_valid);
  EXPECT_EQ(g.neighbor_mode, f[0].neighbor_mode);
  const Batch a = MakeBatch(f), b = MakeBatch({g});
  EXPECT_TRUE(torch::equal(a.agent_history, b.agent_history));
  EXPECT_TRUE(torch::equal(a.future, b.future));
  EXPECT_THROW(train::DecodeFeatures(bytes.substr(0, bytes.size() / 2), "test"), Error);
  EXPECT_THROW(train::DecodeFeatures(bytes + "x", "test"), Error);
}

// Training reads its features from the run folder's feature file (memory does not grow with
// the data): a second run reuses it and trains the same; another features config rebuilds it;
// a damaged file is rebuilt, never read.
TEST_F(ModelTest, TrainFeatureFileIsReusedRebuiltAndNeverReadDamaged) {
  const char* shared = std::getenv("COGDRIVE_SHARED_DATA");
  const std::string data = std::string(shared ? shared : "../shared/data") + "/av2";
  if (!fs::exists(data)) GTEST_SKIP() << "no shared data at " << data;
  const std::string config = (dir_ / "feat.json").string();
  const std::string out = (dir_ / "feat_run").string();
  auto write = [&](int max_agents) {
    std::ofstream(config) << R"({"features": {"max_agents": )" << max_agents << R"(, "max_lanes": 32, "num_neighbors": 8},
      "model": {"hidden": 16, "heads": 2, "encoder_layers": 1, "decoder_layers": 1},
      "data": {"train": ")" << data << R"("}, "optim": {"warmup_steps": 2},
      "train": {"out_dir": ")" << out << R"(", "steps": 3, "batch_size": 2, "log_every": 1, "seed": 3}})";
  };
  train::TrainCommandOptions opt;
  opt.config_path = config;
  opt.threads = 1;
  write(16);
  std::ostringstream log1, log2, log3, log4;
  const train::TrainSummary first = train::RunTraining(opt, log1);
  const fs::path file = fs::path(out) / "features.bin";
  ASSERT_TRUE(fs::exists(file));
  EXPECT_EQ(log1.str().find("reusing the features"), std::string::npos);
  const train::TrainSummary again = train::RunTraining(opt, log2);
  EXPECT_NE(log2.str().find("reusing the features"), std::string::npos) << log2.str();
  EXPECT_EQ(again.num_scenes, first.num_scenes);
  EXPECT_DOUBLE_EQ(again.last_loss, first.last_loss);  // the same features, the same training
  write(12);  // another features config: rebuilt
  train::RunTraining(opt, log3);
  EXPECT_EQ(log3.str().find("reusing the features"), std::string::npos) << log3.str();
  // Damaged (truncated in the middle): rebuilt instead of read.
  fs::resize_file(file, fs::file_size(file) / 2);
  const train::TrainSummary repaired = train::RunTraining(opt, log4);
  EXPECT_EQ(log4.str().find("reusing the features"), std::string::npos) << log4.str();
  EXPECT_EQ(repaired.num_scenes, first.num_scenes);
  // An index of the right key but another layout (the first format had no skipped count: 8
  // bytes fewer after the key) is rebuilt too, and nothing of the bad index survives.
  {
    std::string bytes;
    {
      std::ifstream in(file, std::ios::binary);
      bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
    uint64_t index_at = 0;
    std::memcpy(&index_at, bytes.data() + bytes.size() - 16, 8);
    bytes.erase(index_at + 8, 8);
    std::ofstream(file, std::ios::binary | std::ios::trunc) << bytes;
  }
  std::ostringstream log5;
  const train::TrainSummary rebuilt = train::RunTraining(opt, log5);
  EXPECT_EQ(log5.str().find("reusing the features"), std::string::npos) << log5.str();
  EXPECT_EQ(rebuilt.num_scenes, first.num_scenes);
  std::ostringstream log6;
  train::RunTraining(opt, log6);  // and the rebuilt file is read again
  EXPECT_NE(log6.str().find("reusing the features"), std::string::npos) << log6.str();
}

// Fine-tuning from a checkpoint: the weights are the checkpoint's (with lr 1e-20 and no weight
// decay they stay so within 1e-12), the step count restarts; another network is an error naming
// the key.
TEST_F(ModelTest, TrainInitCheckpointStartsFromItsWeights) {
  const char* shared = std::getenv("COGDRIVE_SHARED_DATA");
  const std::string data = std::string(shared ? shared : "../shared/data") + "/av2";
  if (!fs::exists(data)) GTEST_SKIP() << "no shared data at " << data;
  auto write = [&](const std::string& name, int hidden, const std::string& extra, const std::string& model_extra = "") {
    const std::string config = (dir_ / (name + ".json")).string();
    std::ofstream(config) << R"({"features": {"max_agents": 8, "max_lanes": 16, "num_neighbors": 4},
      "model": {"hidden": )" << hidden << R"(, "heads": 2, "encoder_layers": 1, "decoder_layers": 1)" << model_extra << R"(},
      "data": {"train": ")" << data << R"("}, "optim": {"warmup_steps": 1)" << extra << R"(},
      "train": {"out_dir": ")" << (dir_ / name).string() << R"(", "steps": 2, "batch_size": 2, "seed": 5)"
                          << (name == "base" ? std::string() : R"(, "init_checkpoint": ")" + (dir_ / "base/checkpoint.pt").string() + '"')
                          << "}}";
    return config;
  };
  train::TrainCommandOptions opt;
  opt.threads = 1;
  std::ostringstream log;
  opt.config_path = write("base", 16, "");
  train::RunTraining(opt, log);
  opt.config_path = write("tuned", 16, R"(, "lr": 1e-20, "weight_decay": 0.0)");
  const train::TrainSummary tuned = train::RunTraining(opt, log);
  EXPECT_EQ(tuned.first_step, 0);
  EXPECT_NE(log.str().find("initialised from"), std::string::npos) << log.str();
  auto a = LoadModel((dir_ / "base/checkpoint.pt").string(), torch::kCPU).net->parameters();
  auto b = LoadModel(tuned.checkpoint_path, torch::kCPU).net->parameters();
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(torch::allclose(a[i], b[i], 0.0, 1e-12)) << "parameter " << i;

  // Into the correlated Gaussian: the checkpoint's weights, and the new correlation head
  // from its (zero-output) initialisation.
  opt.config_path = write("correlated", 16, R"(, "lr": 1e-20, "weight_decay": 0.0)",
                          R"(, "output_distribution": "gaussian_correlated")");
  log.str("");
  const train::TrainSummary corr = train::RunTraining(opt, log);
  EXPECT_NE(log.str().find("new parameters (decoder.corr_head)"), std::string::npos) << log.str();
  auto from = LoadModel((dir_ / "base/checkpoint.pt").string(), torch::kCPU).net->named_parameters();
  int fresh = 0;
  for (const auto& p : LoadModel(corr.checkpoint_path, torch::kCPU).net->named_parameters()) {
    if (const torch::Tensor* v = from.find(p.key())) {
      EXPECT_TRUE(torch::allclose(*v, p.value(), 0.0, 1e-12)) << p.key();
    } else {
      ++fresh;
      EXPECT_EQ(p.key().rfind("decoder.corr_head.", 0), 0u) << p.key();
    }
  }
  EXPECT_GT(fresh, 0);

  opt.config_path = write("wider", 32, "");
  try {
    train::RunTraining(opt, log);
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("train.init_checkpoint"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace cogdrive::model
