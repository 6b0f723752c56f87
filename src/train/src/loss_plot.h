// Loss curves of a run as a PNG (private to src/train; no LibTorch).
#pragma once

#include <map>
#include <string>
#include <vector>

namespace cogdrive::train {

struct CurvePoint {
  long long step = 0;
  std::map<std::string, double> values;  // series name -> value (> 0 to be drawn on log axes)
};

// Draws the named series (log10 y axis) against the step and writes `path` atomically.
void WriteLossCurves(const std::string& path, const std::vector<CurvePoint>& points,
                     const std::vector<std::string>& series, const std::string& title);

}  // namespace cogdrive::train
