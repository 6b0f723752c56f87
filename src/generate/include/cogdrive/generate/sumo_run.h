// cogdrive/generate/sumo_run.h — running SUMO's tools (sumo, netconvert) as child processes
// and reading SUMO's floating-car-data (FCD) output.
//
// Processes are started with posix_spawnp and an argument vector (no shell); stdout and
// stderr go to a log file in the work folder. Errors (all cogdrive::Error):
//   - the binary is not on PATH: "<tool> not found on PATH: install the Debian package sumo"
//   - it exits non-zero or is killed: the command, the exit status and the tail of its stderr;
//     the outputs named in ProcessSpec::outputs are removed first.
#pragma once

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include <sys/types.h>

#include "cogdrive/core/geometry.h"

namespace cogdrive::generate {

struct ProcessSpec {
  std::vector<std::string> argv;     // argv[0] is looked up on PATH (unless it has a '/')
  std::string log_path;              // stdout + stderr of the child
  std::vector<std::string> outputs;  // removed when the run fails (partial results)
};

// The full path of `name` on PATH, or "" when absent (names with '/' are checked as given).
std::string FindOnPath(const std::string& name);

// Starts the child (stdin /dev/null; stdout and stderr to log_path, or /dev/null) and
// returns its pid without waiting. Throws cogdrive::Error when argv[0] is not found or does
// not start. The caller reaps it (waitpid).
pid_t StartProcess(const ProcessSpec& spec);
// Runs to completion; throws cogdrive::Error as described above.
void RunProcess(const ProcessSpec& spec);

struct SumoRunOptions {
  std::string sumo_binary = "sumo";
  std::string net_file, route_file;
  std::string fcd_file;          // written; removed on failure
  std::string log_file;          // sumo's stdout/stderr
  double step_length_s = 0.1;    // simulation step = scene step (10 Hz)
  double end_s = 120.0;          // simulated time, seconds
  int seed = 0;                  // SUMO's --seed
  double lane_change_duration_s = 2.0;  // continuous lane changes (no lateral jumps)
  double time_to_teleport_s = 60.0;     // stuck vehicles are teleported after this
};
void RunSumo(const SumoRunOptions& options);
// SUMO's command line for `options` without the binary (RunSumo's, also the co-simulation's
// sumo process, sim/sumo_agents.h); no --fcd-output when fcd_file is empty.
std::vector<std::string> SumoArguments(const SumoRunOptions& options);

// SUMO's conventions against the scene model's (one conversion for the FCD reader and the
// libsumo co-simulation):
//   angle    SUMO: degrees clockwise from north; ours: radians counter-clockwise from +x.
//   position SUMO reports a vehicle's front-bumper centre, a person's centre; ours is the box
//            centre, half the vehicle's length behind the front bumper along its heading.
// (not wrapped to (-pi, pi]: the FCD reader's arithmetic, so shards keep their bytes)
inline double HeadingFromSumoAngle(double angle_deg) { return kPi / 2 - angle_deg * kPi / 180.0; }
inline double SumoAngleFromHeading(double heading_rad) {
  double deg = 90.0 - heading_rad * 180.0 / kPi;
  while (deg < 0.0) deg += 360.0;
  while (deg >= 360.0) deg -= 360.0;
  return deg;
}
inline Vec2 CentreFromSumoPosition(Vec2 sumo_xy, double heading_rad, double length_m, bool is_person) {
  const double shift = is_person ? 0.0 : 0.5 * length_m;
  return {sumo_xy.x - shift * std::cos(heading_rad), sumo_xy.y - shift * std::sin(heading_rad)};
}
inline Vec2 SumoPositionFromCentre(Vec2 centre, double heading_rad, double length_m) {
  return {centre.x + 0.5 * length_m * std::cos(heading_rad), centre.y + 0.5 * length_m * std::sin(heading_rad)};
}

// One FCD sample of one vehicle or person.
struct FcdSample {
  int step = 0;          // round(time / step_length)
  double x = 0, y = 0;   // front-bumper centre (vehicles) in the network frame, metres
  double angle_deg = 0;  // SUMO: degrees clockwise from north
  double speed = 0;      // m/s
  std::string lane;      // SUMO lane id ("" for persons)
};
struct FcdTrack {
  std::string id;
  std::string type;      // SUMO vType id
  bool is_person = false;
  std::vector<FcdSample> samples;  // increasing step
};
// Tracks by id (sorted, so iteration order is deterministic). Throws InputError.
std::map<std::string, FcdTrack> ReadFcd(const std::string& path, double step_length_s);

}  // namespace cogdrive::generate
