#include "cogdrive/map/map.h"

#include "cogdrive/map/polyline.h"

namespace cogdrive {

const char* ToString(LaneType type) {
  switch (type) {
    case LaneType::kVehicle: return "VEHICLE";
    case LaneType::kBike: return "BIKE";
    case LaneType::kBus: return "BUS";
    case LaneType::kUnknown: return "UNKNOWN";
  }
  return "UNKNOWN";
}

Polyline Crossing::Polygon() const { return {edge1[0], edge1[1], edge2[1], edge2[0]}; }

Polyline MidpointLine(const Polyline& left, const Polyline& right, int num_points) {
  if (left.empty() || right.empty()) return {};
  const Polyline l = Resample(left, num_points);
  const Polyline r = Resample(right, num_points);
  Polyline mid(num_points);
  for (int i = 0; i < num_points; ++i) mid[i] = 0.5 * (l[i] + r[i]);
  return mid;
}

}  // namespace cogdrive
