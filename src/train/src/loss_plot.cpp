#include "loss_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "cogdrive/viz/canvas.h"

namespace cogdrive::train {

void WriteLossCurves(const std::string& path, const std::vector<CurvePoint>& points,
                     const std::vector<std::string>& series, const std::string& title) {
  // Plot area in "world" units: x in [0, 100] (steps), y in [0, 50] (log10 loss).
  constexpr double kW = 100.0, kH = 50.0;
  viz::CanvasOptions co;
  co.width_px = 1200;
  co.height_px = 720;
  viz::Canvas canvas(co);
  canvas.SetView({kW / 2, kH / 2 - 2}, kW / 2 + 9);
  long long max_step = 1;
  double lo = 1e300, hi = -1e300;
  for (const auto& p : points) {
    max_step = std::max(max_step, p.step);
    for (const auto& name : series) {
      auto it = p.values.find(name);
      if (it != p.values.end() && it->second > 0 && std::isfinite(it->second)) {
        lo = std::min(lo, std::log10(it->second));
        hi = std::max(hi, std::log10(it->second));
      }
    }
  }
  if (!(lo <= hi)) lo = -1, hi = 1;
  lo = std::floor(lo), hi = std::ceil(hi);
  if (hi - lo < 1) hi = lo + 1;
  auto X = [&](double step) { return kW * step / max_step; };
  auto Y = [&](double log_value) { return kH * (log_value - lo) / (hi - lo); };
  const viz::Color axis{0.2, 0.2, 0.2, 1}, grid{0.85, 0.85, 0.85, 1};
  for (double e = lo; e <= hi + 1e-9; e += 1) {
    canvas.DrawPolyline({{0, Y(e)}, {kW, Y(e)}}, grid, 1);
    char label[32];
    std::snprintf(label, sizeof label, "1e%d", static_cast<int>(e));
    canvas.DrawText({-4, Y(e)}, label, axis, 13);
  }
  for (int i = 0; i <= 4; ++i) {
    const double step = max_step * i / 4.0;
    canvas.DrawText({X(step), -3}, std::to_string(static_cast<long long>(step)), axis, 13);
  }
  canvas.DrawText({kW / 2, -6.5}, "step", axis, 14);
  canvas.DrawPolyline({{0, 0}, {kW, 0}}, axis, 1.5);
  canvas.DrawPolyline({{0, 0}, {0, kH}}, axis, 1.5);
  const viz::Color palette[] = {{0.12, 0.47, 0.71, 1}, {1.0, 0.5, 0.05, 1}, {0.17, 0.63, 0.17, 1},
                                {0.84, 0.15, 0.16, 1}, {0.58, 0.40, 0.74, 1}, {0.55, 0.34, 0.29, 1}};
  std::vector<viz::LegendEntry> legend;
  for (size_t s = 0; s < series.size(); ++s) {
    Polyline line;
    for (const auto& p : points) {
      auto it = p.values.find(series[s]);
      if (it != p.values.end() && it->second > 0 && std::isfinite(it->second))
        line.push_back({X(p.step), Y(std::log10(it->second))});
    }
    const viz::Color c = palette[s % 6];
    if (line.size() >= 2) canvas.DrawPolyline(line, c, 2.0);
    legend.push_back({series[s], c, true, false});
  }
  canvas.DrawTitle(title);
  canvas.DrawLegend(legend);
  canvas.WritePng(path);
}

}  // namespace cogdrive::train
