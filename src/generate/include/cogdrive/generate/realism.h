// cogdrive/generate/realism.h — what separates a generated scene's tracks from a real
// tracker's logs (issue 14): SUMO drivers follow lane centres exactly, every agent is seen
// from its first step to its last, and no car is parked. Opt-in (`generate --realism av2`);
// all zero = the scene as simulated, byte for byte.
//
//   position noise   AR(1) noise on every track's x, y (focal included), history and future
//                    alike (a real log's ground truth comes from the same tracker): sd
//                    position_noise_m, coefficient noise_correlation per 0.1 s step.
//                    Velocities and headings stay the simulation's (a tracker's smoothed
//                    estimates).
//   late starts      late_start_share of the non-focal tracks seen from step 0 are first seen
//                    at a step drawn uniformly in [1, num_observed - 2] (AV2's tracks that
//                    appear inside the history).
//   occlusion gaps   gap_share of the non-focal tracks lose one run of 3-15 history steps,
//                    never their last observed step.
//   lateral offsets  every vehicle, bus, motorcycle and bicycle track (focal included) is moved
//                    across its heading by an AR(1) offset, sd lateral_offset_m, coefficient
//                    lateral_correlation per 0.1 s step: drivers who keep off the lane centre
//                    (SUMO's follow it exactly). Off in the av2 preset (`generate
//                    --lateral-offset M` turns it on).
//   parked cars      up to parked_vehicles static vehicles beside the rightmost lanes (not in
//                    junctions), off the drivable surface (map/drivable_surface.h: lanes and
//                    junction areas; crossings lie on it), clear of every track by
//                    0.3 m at every step. They are not in the simulation: the drivers do not
//                    see them, and nothing drives where they stand.
// The interaction labels are computed before (from the clean tracks). Deterministic in
// `seed`: the same scene and seed give the same bytes.
//
// Frame and units: the scene's map frame, metres, steps of the scene's dt.
#pragma once

#include <cstdint>

#include "cogdrive/core/scenario.h"

namespace cogdrive::generate {

struct RealismOptions {
  double position_noise_m = 0.0;   // sd of the tracker noise on x and y, m
  double noise_correlation = 0.9;  // AR(1) coefficient per step, [0, 1)
  double late_start_share = 0.0;   // [0, 1]
  double gap_share = 0.0;          // [0, 1]
  int parked_vehicles = 0;         // >= 0, per scene (fewer where no room)
  double lateral_offset_m = 0.0;   // sd of the drivers' offset across the heading, m
  double lateral_correlation = 0.995;  // its AR(1) coefficient per step, [0, 1) (~20 s)

  bool Any() const {
    return position_noise_m > 0 || late_start_share > 0 || gap_share > 0 || parked_vehicles > 0 || lateral_offset_m > 0;
  }
  bool IsValid(std::string* why) const;
  // The preset of `generate --realism av2`: noise 0.10 m (0.9), late starts 0.3, gaps 0.1,
  // up to 6 parked cars. Eyeballed from the four AV2 scenes in ../shared/data (parked cars
  // along the kerbs, tracks appearing mid-history), not fitted to them.
  static RealismOptions Av2();
};

// Applies `options` to `scene` (a generated scene with its map). Throws nothing on valid input.
void ApplyRealism(const RealismOptions& options, uint64_t seed, Scenario* scene);

}  // namespace cogdrive::generate
