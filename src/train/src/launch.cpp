// DistributedOptions, their resolution from flags / environment, and the local launcher of
// `cogdrive train --nproc N` (no LibTorch here).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <ostream>
#include <string>
#include <vector>

#include "cogdrive/core/error.h"
#include "cogdrive/train/train.h"

extern char** environ;

namespace cogdrive::train {

bool DistributedOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (world_size < 1) return fail("world_size: expected >= 1, got " + std::to_string(world_size));
  if (rank < 0 || rank >= world_size)
    return fail("rank: expected 0.." + std::to_string(world_size - 1) + ", got " + std::to_string(rank));
  if (world_size > 1 && master_addr.empty()) return fail("master: expected HOST:PORT");
  if (master_port < 1 || master_port > 65535) return fail("master port: expected 1..65535, got " + std::to_string(master_port));
  if (!(timeout_s > 0) || !std::isfinite(timeout_s)) return fail("timeout_s: expected > 0");
  return true;
}

namespace {

int ParseInt(const std::string& text, const std::string& what) {
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || errno != 0 || v < 0 || v > 1000000)
    throw ConfigError(what, "expected a non-negative integer, got '" + text + "'");
  return static_cast<int>(v);
}

std::string Env(const char* name) {
  const char* v = std::getenv(name);
  return v ? v : "";
}

}  // namespace

DistributedOptions ResolveDistributed(int rank, int world_size, const std::string& master, double timeout_s) {
  DistributedOptions d;
  d.timeout_s = timeout_s;
  const bool flags = world_size > 0 || rank >= 0 || !master.empty();
  if (flags) {
    if (world_size <= 0 || rank < 0 || master.empty())
      throw ConfigError("--rank/--world-size/--master", "give all three (or none, and set RANK, WORLD_SIZE, MASTER_ADDR, MASTER_PORT)");
    d.rank = rank;
    d.world_size = world_size;
    const size_t colon = master.rfind(':');
    if (colon == std::string::npos || colon == 0)
      throw ConfigError("--master", "expected HOST:PORT, got '" + master + "'");
    d.master_addr = master.substr(0, colon);
    d.master_port = ParseInt(master.substr(colon + 1), "--master");
  } else if (!Env("WORLD_SIZE").empty()) {
    d.world_size = ParseInt(Env("WORLD_SIZE"), "WORLD_SIZE");
    if (Env("RANK").empty()) throw ConfigError("RANK", "WORLD_SIZE is set but RANK is not");
    d.rank = ParseInt(Env("RANK"), "RANK");
    if (!Env("MASTER_ADDR").empty()) d.master_addr = Env("MASTER_ADDR");
    if (!Env("MASTER_PORT").empty()) d.master_port = ParseInt(Env("MASTER_PORT"), "MASTER_PORT");
  }
  std::string why;
  if (!d.IsValid(&why)) throw ConfigError(flags ? "--rank/--world-size/--master" : "RANK/WORLD_SIZE/MASTER_PORT", why);
  return d;
}

namespace {

int FreeLocalPort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw Error(std::string("cannot open a socket: ") + std::strerror(errno));
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  socklen_t len = sizeof(addr);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
    ::close(fd);
    throw Error(std::string("cannot find a free local port: ") + std::strerror(errno));
  }
  const int port = ntohs(addr.sin_port);
  ::close(fd);
  return port;
}

std::string HowItEnded(int status) {
  if (WIFEXITED(status)) return "exited with status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return std::string("was killed by signal ") + std::to_string(WTERMSIG(status)) + " (" +
                                  strsignal(WTERMSIG(status)) + ")";
  return "ended abnormally";
}

}  // namespace

std::vector<std::string> WorkerCommand(int argc, const char* const* argv) {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  std::vector<std::string> command = {ec ? std::string(argv[0]) : self.string()};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--nproc") {
      ++i;
      continue;
    }
    if (a.rfind("--nproc=", 0) == 0) continue;
    command.push_back(a);
  }
  return command;
}

int LaunchLocalWorkers(const std::vector<std::string>& worker_command, int nproc, std::ostream& log) {
  if (nproc < 1) throw ConfigError("--nproc", "expected >= 1, got " + std::to_string(nproc));
  if (worker_command.empty()) throw ConfigError("--nproc", "no worker command");
  const int port = FreeLocalPort();
  std::vector<pid_t> pids(nproc, -1);
  for (int r = 0; r < nproc; ++r) {
    std::vector<std::string> args = worker_command;
    for (const std::string& a : {std::string("--rank"), std::to_string(r), std::string("--world-size"),
                                 std::to_string(nproc), std::string("--master"), "127.0.0.1:" + std::to_string(port)})
      args.push_back(a);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = -1;
    const int rc = posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ);
    if (rc != 0) {
      for (int q = 0; q < r; ++q) ::kill(pids[q], SIGTERM);
      for (int q = 0; q < r; ++q) ::waitpid(pids[q], nullptr, 0);
      throw Error("cannot start worker " + std::to_string(r) + " (" + worker_command[0] + "): " + std::strerror(rc));
    }
    pids[r] = pid;
  }
  log << "started " << nproc << " ranks (master 127.0.0.1:" << port << ")\n" << std::flush;
  int exit_code = 0, remaining = nproc;
  while (remaining > 0) {
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, 0);
    if (pid < 0) {
      if (errno == EINTR) continue;
      break;
    }
    int r = 0;
    while (r < nproc && pids[r] != pid) ++r;
    if (r == nproc) continue;
    pids[r] = -1;
    --remaining;
    const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    if (!ok && exit_code == 0) {
      log << "error: rank " << r << " of " << nproc << " " << HowItEnded(status) << "; stopping the other ranks\n"
          << std::flush;
      exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 1;
      for (pid_t other : pids)
        if (other > 0) ::kill(other, SIGTERM);
    }
  }
  return exit_code;
}

}  // namespace cogdrive::train
