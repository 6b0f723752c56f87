#include "utm_projection.h"

#include <cmath>

#include "cogdrive/core/error.h"

namespace cogdrive::io {

UtmProjection::UtmProjection(double origin_lat, double origin_lon, const std::string& option_name)
    : ctx_(proj_context_create(), proj_context_destroy), pj_(nullptr, proj_destroy) {
  proj_log_level(ctx_.get(), PJ_LOG_NONE);
  const int zone = static_cast<int>(std::floor((origin_lon + 180.0) / 6.0)) + 1;
  const std::string definition =
      "+proj=utm +zone=" + std::to_string(zone) + " +ellps=WGS84 +datum=WGS84 +units=m";
  pj_.reset(proj_create(ctx_.get(), definition.c_str()));
  if (!pj_)
    throw ConfigError(option_name, definition + ": " +
                                       proj_context_errno_string(ctx_.get(), proj_context_errno(ctx_.get())));
  origin_ = Raw(origin_lat, origin_lon);
  if (!IsFinite(origin_)) throw ConfigError(option_name, "origin cannot be projected");
}

Vec2 UtmProjection::Raw(double lat, double lon) const {
  const PJ_COORD out =
      proj_trans(pj_.get(), PJ_FWD, proj_coord(proj_torad(lon), proj_torad(lat), 0, 0));
  return {out.enu.e, out.enu.n};  // HUGE_VAL when the point cannot be projected
}

std::pair<double, double> UtmProjection::Inverse(Vec2 local) const {
  const Vec2 p = local + origin_;
  const PJ_COORD out = proj_trans(pj_.get(), PJ_INV, proj_coord(p.x, p.y, 0, 0));
  return {proj_todeg(out.lp.phi), proj_todeg(out.lp.lam)};
}

}  // namespace cogdrive::io
