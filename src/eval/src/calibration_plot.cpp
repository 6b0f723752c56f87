// The calibration picture of `cogdrive eval --plot DIR` (evaluate.h: WriteCalibrationPlot).
#include <cmath>
#include <cstdio>
#include <string>

#include "cogdrive/eval/evaluate.h"
#include "cogdrive/viz/canvas.h"

namespace cogdrive::eval {

void WriteCalibrationPlot(const std::string& png_path, const EvalReport& report) {
  // World units: the reliability panel is x, y in [0, 100] (probability * 100), the coverage
  // panel x in [130, 230] (horizon), y in [0, 100] (share * 100).
  viz::CanvasOptions co;
  co.width_px = 1400;
  co.height_px = 720;
  viz::Canvas canvas(co);
  canvas.SetView({115, 48}, 128);
  const viz::Color axis{0.2, 0.2, 0.2, 1}, grid{0.85, 0.85, 0.85, 1}, bar{0.12, 0.47, 0.71, 0.8},
      gap{0.84, 0.15, 0.16, 0.35}, one{0.17, 0.63, 0.17, 1}, two{1.0, 0.5, 0.05, 1};
  const MetricSums& m = report.overall;
  auto frame = [&](double x0, const std::string& xlabel, const std::string& ylabel, double ylabel_x) {
    for (int i = 0; i <= 10; i += 2) {
      canvas.DrawPolyline({{x0, i * 10.0}, {x0 + 100, i * 10.0}}, grid, 1);
      canvas.DrawText({x0 - 5, i * 10.0}, std::to_string(i / 10) + "." + std::to_string(i % 10), axis, 13);
    }
    canvas.DrawPolyline({{x0, 0}, {x0 + 100, 0}}, axis, 1.5);
    canvas.DrawPolyline({{x0, 0}, {x0, 100}}, axis, 1.5);
    canvas.DrawText({x0 + 50, -9}, xlabel, axis, 14);
    canvas.DrawText({x0 + ylabel_x, 104}, ylabel, axis, 14);
  };

  // Reliability: per bin, accuracy (bar) against the bin's mean confidence (the gap in red).
  frame(0, "probability of the most probable mode", "share whose most probable mode is the best (bars)", 50);
  canvas.DrawPolyline({{0, 0}, {100, 100}}, axis, 1, /*dashed=*/true);
  constexpr int kBins = MetricSums::kCalibrationBins;
  canvas.DrawText({100, -4}, "1.0", axis, 11);
  for (int b = 0; b < kBins; ++b) {
    const double lo = 100.0 * b / kBins, hi = 100.0 * (b + 1) / kBins;
    canvas.DrawText({lo, -4}, "0." + std::to_string(b), axis, 11);
    const int n = m.bin_count[b];
    if (n == 0) continue;
    const double acc = 100.0 * m.bin_correct[b] / n, conf = 100.0 * m.bin_confidence[b] / n;
    canvas.DrawPolygon({{lo + 1, 0}, {hi - 1, 0}, {hi - 1, acc}, {lo + 1, acc}}, bar);
    canvas.DrawPolygon({{lo + 1, acc}, {hi - 1, acc}, {hi - 1, conf}, {lo + 1, conf}}, gap);
    canvas.DrawText({(lo + hi) / 2, std::max(acc, conf) + 3}, "n=" + std::to_string(n), axis, 11);
  }

  // Coverage of the best mode's covariance per horizon step, against the Gaussian shares.
  const double x0 = 130;
  const size_t T = m.coverage_count.size();
  frame(x0, "horizon (s)", "share of true points inside the 1 / 2 sigma ellipse", 30);
  canvas.DrawPolyline({{x0, 39.3}, {x0 + 100, 39.3}}, one, 1, true);
  canvas.DrawPolyline({{x0, 86.5}, {x0 + 100, 86.5}}, two, 1, true);
  // The same ellipses under independent Laplace axes (the model's outputs): 52.4 % / 86.2 %.
  const viz::Color laplace{0.5, 0.5, 0.5, 1};
  canvas.DrawPolyline({{x0, 52.4}, {x0 + 100, 52.4}}, laplace, 1, true);
  canvas.DrawText({x0 + 88, 55.5}, "Laplace 52.4 %", laplace, 11);
  if (T > 0) {
    const double horizon_s = T * report.dt_s;
    for (int i = 0; i <= 4; ++i) {
      char label[32];
      std::snprintf(label, sizeof label, "%.1f", horizon_s * i / 4);
      canvas.DrawText({x0 + 25.0 * i, -4}, label, axis, 12);
    }
    Polyline c1, c2;
    for (size_t s = 0; s < T; ++s) {
      if (m.coverage_count[s] == 0) continue;
      const double x = x0 + 100.0 * (s + 1) / T;
      c1.push_back({x, 100.0 * m.coverage_1sigma[s] / m.coverage_count[s]});
      c2.push_back({x, 100.0 * m.coverage_2sigma[s] / m.coverage_count[s]});
    }
    if (c1.size() >= 2) canvas.DrawPolyline(c1, one, 2.5);
    if (c2.size() >= 2) canvas.DrawPolyline(c2, two, 2.5);
  } else {
    canvas.DrawText({x0 + 50, 50}, "no covariances in these predictions", axis, 16);
  }

  char title[256];
  std::snprintf(title, sizeof title, "%s, K = %d, %d %s tracks: ece %.3f, mean p(best mode) %.3f",
                report.source.c_str(), report.k, m.num_targets, ToString(report.targets), m.Ece(),
                m.num_targets > 0 ? m.p_best / m.num_targets : 0.0);
  canvas.DrawTitle(title);
  canvas.DrawLegend({{"accuracy per bin", bar, false, false},
                     {"gap to the bin's confidence", gap, false, false},
                     {"1 sigma (Gaussian 39.3 %, dashed)", one, true, false},
                     {"2 sigma (Gaussian 86.5 %, dashed)", two, true, false}});
  canvas.WritePng(png_path);
}

}  // namespace cogdrive::eval
