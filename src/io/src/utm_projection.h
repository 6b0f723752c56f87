// src/io/src/utm_projection.h (private to io) — the INTERACTION dataset's map projection:
// lat/lon (degrees, WGS84) <-> local metres = UTM (WGS84) of the origin longitude's zone
// minus the projected origin, exactly as the dataset's LL2XYProjector (pyproj) does.
#pragma once

#include <memory>
#include <string>
#include <utility>

#include <proj.h>

#include "cogdrive/core/geometry.h"

namespace cogdrive::io {

class UtmProjection {
 public:
  // Throws ConfigError naming `option_name` when the origin cannot be projected.
  UtmProjection(double origin_lat, double origin_lon, const std::string& option_name);
  // Local metres; non-finite when the point cannot be projected.
  Vec2 Forward(double lat, double lon) const { return Raw(lat, lon) - origin_; }
  // {lat, lon} in degrees.
  std::pair<double, double> Inverse(Vec2 local) const;

 private:
  Vec2 Raw(double lat, double lon) const;
  std::unique_ptr<PJ_CONTEXT, decltype(&proj_context_destroy)> ctx_;
  std::unique_ptr<PJ, decltype(&proj_destroy)> pj_;
  Vec2 origin_;
};

}  // namespace cogdrive::io
