#include "cogdrive/generate/sumo_run.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <pugixml.hpp>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"

extern char** environ;

namespace cogdrive::generate {

namespace {

std::string Tail(const std::string& path, size_t max_chars) {
  std::string text;
  try {
    text = ReadFileText(path);
  } catch (const Error&) {
    return "(no log)";
  }
  if (text.size() > max_chars) text = "..." + text.substr(text.size() - max_chars);
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  return text;
}

std::string Joined(const std::vector<std::string>& argv) {
  std::string s;
  for (const auto& a : argv) s += (s.empty() ? "" : " ") + a;
  return s;
}

}  // namespace

std::string FindOnPath(const std::string& name) {
  if (name.empty()) return "";
  if (name.find('/') != std::string::npos) return ::access(name.c_str(), X_OK) == 0 ? name : "";
  const char* path = std::getenv("PATH");
  std::istringstream dirs(path ? path : "/usr/bin:/bin");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    const std::string candidate = (dir.empty() ? "." : dir) + "/" + name;
    struct stat st {};
    if (::stat(candidate.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::access(candidate.c_str(), X_OK) == 0)
      return candidate;
  }
  return "";
}

pid_t StartProcess(const ProcessSpec& spec) {
  COGDRIVE_CHECK(!spec.argv.empty(), "StartProcess without argv");
  const std::string& tool = spec.argv[0];
  const std::string binary = FindOnPath(tool);
  if (binary.empty()) throw Error(tool + " not found on PATH: install the Debian package sumo");

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  const std::string log = spec.log_path.empty() ? "/dev/null" : spec.log_path;
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  std::vector<char*> args;
  for (const auto& a : spec.argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, binary.c_str(), &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw Error("cannot start " + binary + ": " + std::strerror(rc));
  return pid;
}

void RunProcess(const ProcessSpec& spec) {
  const pid_t pid = StartProcess(spec);
  const std::string& tool = spec.argv[0];
  const std::string log = spec.log_path.empty() ? "/dev/null" : spec.log_path;
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) throw Error("waitpid for " + tool + ": " + std::strerror(errno));
  }
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return;
  for (const auto& out : spec.outputs) std::remove(out.c_str());
  const std::string how = WIFEXITED(status) ? "exited with status " + std::to_string(WEXITSTATUS(status))
                                            : "was killed by signal " + std::to_string(WTERMSIG(status));
  throw Error(tool + " " + how + " (command: " + Joined(spec.argv) + "); its output ends:\n" +
              Tail(log, 2000));
}

std::vector<std::string> SumoArguments(const SumoRunOptions& o) {
  char buf[64];
  auto num = [&](double v) {
    std::snprintf(buf, sizeof buf, "%g", v);
    return std::string(buf);
  };
  std::vector<std::string> args = {"--net-file", o.net_file, "--route-files", o.route_file};
  if (!o.fcd_file.empty()) args.insert(args.end(), {"--fcd-output", o.fcd_file, "--fcd-output.geo", "false"});
  args.insert(args.end(), {"--step-length", num(o.step_length_s),
                           "--end", num(o.end_s),
                           "--seed", std::to_string(o.seed),
                           "--lanechange.duration", num(o.lane_change_duration_s),
                           "--time-to-teleport", num(o.time_to_teleport_s),
                           "--collision.action", "warn",
                           "--collision.check-junctions", "true",
                           "--no-step-log", "true",
                           "--no-warnings", "true",
                           "--duration-log.disable", "true",
                           "--xml-validation", "never"});
  return args;
}

void RunSumo(const SumoRunOptions& o) {
  ProcessSpec spec;
  spec.argv = {o.sumo_binary};
  for (std::string& a : SumoArguments(o)) spec.argv.push_back(std::move(a));
  spec.log_path = o.log_file;
  spec.outputs = {o.fcd_file};
  RunProcess(spec);
}

std::map<std::string, FcdTrack> ReadFcd(const std::string& path, double step_length_s) {
  pugi::xml_document doc;
  const pugi::xml_parse_result parsed = doc.load_file(path.c_str());
  if (!parsed) throw InputError(path, "", std::string("XML: ") + parsed.description());
  const pugi::xml_node root = doc.child("fcd-export");
  if (!root) throw InputError(path, "fcd-export", "missing root element");
  std::map<std::string, FcdTrack> tracks;
  for (pugi::xml_node ts : root.children("timestep")) {
    const double time = ts.attribute("time").as_double(NAN);
    if (!std::isfinite(time)) throw InputError(path, "timestep", "missing time");
    const int step = static_cast<int>(std::lround(time / step_length_s));
    for (pugi::xml_node v : ts.children()) {
      const bool person = std::strcmp(v.name(), "person") == 0;
      if (!person && std::strcmp(v.name(), "vehicle") != 0) continue;
      const std::string id = v.attribute("id").as_string();
      FcdTrack& track = tracks[id];
      if (track.id.empty()) {
        track.id = id;
        track.type = v.attribute("type").as_string();
        track.is_person = person;
      }
      FcdSample s;
      s.step = step;
      s.x = v.attribute("x").as_double(NAN);
      s.y = v.attribute("y").as_double(NAN);
      s.angle_deg = v.attribute("angle").as_double(NAN);
      s.speed = v.attribute("speed").as_double(NAN);
      s.lane = v.attribute("lane").as_string();
      if (!std::isfinite(s.x) || !std::isfinite(s.y) || !std::isfinite(s.angle_deg) || !std::isfinite(s.speed))
        throw InputError(path, "vehicle " + id, "non-numeric x/y/angle/speed at time " + std::to_string(time));
      track.samples.push_back(std::move(s));
    }
  }
  return tracks;
}

}  // namespace cogdrive::generate
