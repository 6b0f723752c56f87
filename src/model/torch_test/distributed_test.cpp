// Data-parallel training (issue 16): 2 ranks equal 1 process on the same global batch; a rank
// that dies stops the other with an error naming it, within the timeout, and --resume goes on
// from the last checkpoint; ranks with different configs are refused. Runs the CLI (the
// processes must be fresh: c10d and torch's thread pools do not survive a fork).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cogdrive/model/checkpoint.h"

extern char** environ;

namespace cogdrive::model {
namespace {

namespace fs = std::filesystem;

class DistributedTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // The CLI is built next to this binary (build/bin; a dependency of this target).
    const char* shared = std::getenv("COGDRIVE_SHARED_DATA");
    cli_ = (fs::read_symlink("/proc/self/exe").parent_path() / "cogdrive").string();
    ASSERT_TRUE(fs::exists(cli_)) << cli_ << " does not exist";
    data_ = std::string(shared ? shared : "../shared/data") + "/av2";
    if (!fs::exists(data_)) GTEST_SKIP() << "no shared data at " << data_;
    dir_ = fs::temp_directory_path() /
           ("cogdrive_dist_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  // A small model on the four real scenes; global batch 4.
  std::string Config(const std::string& name, int steps, const std::string& lr = "1e-3") {
    const std::string path = (dir_ / (name + ".json")).string();
    std::ofstream(path) << R"({"features": {"max_agents": 16, "max_lanes": 32, "num_neighbors": 8},
      "model": {"hidden": 16, "heads": 2, "encoder_layers": 1, "decoder_layers": 1},
      "data": {"train": ")" << data_ << R"("}, "optim": {"warmup_steps": 2, "lr": )" << lr << R"(, "eps": 1e-4},
      "train": {"out_dir": ")" << (dir_ / name).string() << R"(", "steps": )" << steps
                        << R"(, "batch_size": 4, "checkpoint_every": 5, "log_every": 5, "seed": 3, "threads": 1}})";
    return path;
  }
  int Run(const std::string& args, std::string* output) {
    const std::string out = (dir_ / "out.txt").string();
    const int status = std::system((cli_ + " " + args + " > " + out + " 2>&1").c_str());
    std::ifstream in(out);
    output->assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  // Starts `cogdrive ARGS...` with stderr into `log`; returns the pid.
  pid_t Spawn(const std::vector<std::string>& args, const std::string& log) {
    std::vector<std::string> all = {cli_};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    pid_t pid = -1;
    EXPECT_EQ(posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ), 0);
    posix_spawn_file_actions_destroy(&fa);
    return pid;
  }
  // Waits up to `seconds` for pid; returns its wait status, or -1 (then kills it).
  static int WaitFor(pid_t pid, double seconds) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    int status = 0;
    while (std::chrono::steady_clock::now() < until) {
      if (::waitpid(pid, &status, WNOHANG) == pid) return status;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
    return -1;
  }
  static std::string Read(const fs::path& p) {
    std::ifstream in(p);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  static int FreePort() { return 20000 + static_cast<int>(::getpid() % 20000); }

  std::string cli_, data_;
  fs::path dir_;
};

// 2 ranks x 2 scenes train the model 1 process x 4 scenes trains: 20 steps of AdamW, every
// parameter within 1e-4 relative (measured: 2e-6). The gradients differ by float summation
// order only; AdamW's eps is 1e-4 here because with the default 1e-8 its first steps are
// lr * g / |g| on elements whose gradient is ~1e-9, which turns rounding into lr-sized
// differences (measured with 1e-8: 53 of 30041 elements beyond 1e-5, worst 7e-4).
TEST_F(DistributedTest, TwoRanksTrainTheModelOneProcessTrains) {
  std::string out;
  ASSERT_EQ(Run("train " + Config("one", 20) + " --no-progress", &out), 0) << out;
  ASSERT_EQ(Run("train " + Config("two", 20) + " --nproc 2 --no-progress", &out), 0) << out;
  EXPECT_NE(out.find("started 2 ranks"), std::string::npos) << out;
  EXPECT_NE(out.find("2 ranks joined"), std::string::npos) << out;
  auto a = LoadModel((dir_ / "one/checkpoint.pt").string(), torch::kCPU);
  auto b = LoadModel((dir_ / "two/checkpoint.pt").string(), torch::kCPU);
  EXPECT_EQ(a.state.step, 20);
  EXPECT_EQ(b.state.step, 20);
  const auto pa = a.net->parameters(), pb = b.net->parameters();
  ASSERT_EQ(pa.size(), pb.size());
  double worst = 0.0, moved = 0.0;
  for (size_t i = 0; i < pa.size(); ++i) {
    const double scale = std::max(1.0, pa[i].abs().max().item<double>());
    worst = std::max(worst, (pa[i] - pb[i]).abs().max().item<double>() / scale);
  }
  // Not a vacuous comparison: steps 2..20 moved the weights far more than the tolerance.
  ASSERT_EQ(Run("train " + Config("zero", 1) + " --no-progress", &out), 0) << out;
  auto z = LoadModel((dir_ / "zero/checkpoint.pt").string(), torch::kCPU).net->parameters();
  for (size_t i = 0; i < pa.size(); ++i) moved = std::max(moved, (pa[i] - z[i]).abs().max().item<double>());
  EXPECT_LE(worst, 1e-4);
  EXPECT_GT(moved, 5e-3);  // 50x the tolerance
  // Rank 0 alone wrote the log: one line per 5 steps.
  std::istringstream log(Read(dir_ / "two/log.jsonl"));
  int lines = 0;
  for (std::string line; std::getline(log, line);) ++lines;
  EXPECT_EQ(lines, 4);
}

// Kill rank 1 mid-run: rank 0 stops within the timeout with an error naming itself and the
// failed collective; the checkpoint left is intact, and --resume (2 ranks) continues from it.
TEST_F(DistributedTest, ADeadRankStopsTheOthersAndTheRunResumes) {
  const std::string config = Config("run", 100000);
  const std::string master = "127.0.0.1:" + std::to_string(FreePort());
  auto rank = [&](int r) {
    return Spawn({"train", config, "--rank", std::to_string(r), "--world-size", "2", "--master", master,
                  "--dist-timeout", "10", "--no-progress"},
                 (dir_ / ("rank" + std::to_string(r) + ".log")).string());
  };
  const pid_t r0 = rank(0), r1 = rank(1);
  const fs::path ckpt = dir_ / "run/checkpoint.pt";
  for (int i = 0; i < 1200 && !fs::exists(ckpt); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_TRUE(fs::exists(ckpt)) << Read(dir_ / "rank0.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ::kill(r1, SIGKILL);
  ::waitpid(r1, nullptr, 0);
  const auto t0 = std::chrono::steady_clock::now();
  const int status = WaitFor(r0, 30.0);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_NE(status, -1) << "rank 0 did not stop within 30 s";
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) != 0)
      << (WIFSIGNALED(status) ? std::string("killed by ") + strsignal(WTERMSIG(status)) : "exit 0");
  EXPECT_LE(took, 15.0);  // the 10 s timeout, plus the time to report
  const std::string log0 = Read(dir_ / "rank0.log");
  EXPECT_NE(log0.find("rank 0 of 2"), std::string::npos) << log0;
  EXPECT_NE(log0.find("failed"), std::string::npos) << log0;
  // The last good checkpoint loads; the resumed run starts exactly there.
  const long long saved = LoadModel(ckpt.string(), torch::kCPU).state.step;
  EXPECT_GT(saved, 0);
  EXPECT_EQ(saved % 5, 0);
  std::string out;
  ASSERT_EQ(Run("train " + config + " --resume --nproc 2 --no-progress --until-step " + std::to_string(saved + 3), &out), 0) << out;
  EXPECT_NE(out.find("trained steps " + std::to_string(saved) + ".." + std::to_string(saved + 3)), std::string::npos) << out;
  EXPECT_EQ(LoadModel(ckpt.string(), torch::kCPU).state.step, saved + 3);
}

// Ranks whose configs differ are refused at start-up, naming the rank.
TEST_F(DistributedTest, RanksWithDifferentConfigsAreRefused) {
  const std::string master = "127.0.0.1:" + std::to_string(FreePort() + 1);
  const std::string a = Config("a", 5), b = Config("a_other", 5, "2e-3");
  // The same out_dir for both would be the user's intent; the lr differs.
  const pid_t r0 = Spawn({"train", a, "--rank", "0", "--world-size", "2", "--master", master, "--dist-timeout", "10"},
                         (dir_ / "r0.log").string());
  const pid_t r1 = Spawn({"train", b, "--rank", "1", "--world-size", "2", "--master", master, "--dist-timeout", "10"},
                         (dir_ / "r1.log").string());
  const int s0 = WaitFor(r0, 30.0), s1 = WaitFor(r1, 30.0);
  ASSERT_NE(s0, -1);
  ASSERT_NE(s1, -1);
  EXPECT_TRUE(WIFEXITED(s0) && WEXITSTATUS(s0) != 0);
  EXPECT_TRUE(WIFEXITED(s1) && WEXITSTATUS(s1) != 0);
  const std::string log = Read(dir_ / "r0.log") + Read(dir_ / "r1.log");
  EXPECT_NE(log.find("the config of rank(s) 1 differs from rank 0's"), std::string::npos) << log;
}

// Bad distributed settings are errors naming the flag.
TEST_F(DistributedTest, BadSettingsNameTheFlag) {
  std::string out;
  EXPECT_NE(Run("train " + Config("x", 2) + " --rank 2 --world-size 2 --master 127.0.0.1:1234", &out), 0);
  EXPECT_NE(out.find("rank: expected 0..1, got 2"), std::string::npos) << out;
  EXPECT_NE(Run("train " + Config("x", 2) + " --rank 0 --world-size 2 --master nohostport", &out), 0);
  EXPECT_NE(out.find("--master: expected HOST:PORT"), std::string::npos) << out;
  EXPECT_NE(Run("train " + Config("x", 2) + " --nproc 3", &out), 0);
  EXPECT_NE(out.find("does not divide by the world size 3"), std::string::npos) << out;
}

}  // namespace
}  // namespace cogdrive::model
