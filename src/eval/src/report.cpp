#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <vector>

#include <nlohmann/json.hpp>

#include "cogdrive/eval/evaluate.h"

namespace cogdrive::eval {

namespace {

using ojson = nlohmann::ordered_json;

// Share of the counted points inside, over the steps [0, T), -1 when nothing was counted.
double CoverageShare(const std::vector<int>& count, const std::vector<int>& inside) {
  long n = 0, in = 0;
  for (size_t s = 0; s < count.size(); ++s) n += count[s], in += inside[s];
  return n > 0 ? static_cast<double>(in) / n : -1.0;
}

void PutMetrics(const MetricSums& m, int k, ojson* j) {
  const std::string ks = std::to_string(k);
  (*j)["num_scenes"] = m.num_scenes;
  (*j)["num_targets"] = m.num_targets;
  if (m.num_targets > 0) {
    const double n = m.num_targets;
    (*j)["minADE_1"] = m.ade_1 / n;
    (*j)["minFDE_1"] = m.fde_1 / n;
    (*j)["MR_1"] = m.missed_1 / n;
    (*j)["brier_minFDE_1"] = m.brier_1 / n;
    (*j)["minADE_" + ks] = m.ade_k / n;
    (*j)["minFDE_" + ks] = m.fde_k / n;
    (*j)["MR_" + ks] = m.missed_k / n;
    (*j)["brier_minFDE_" + ks] = m.brier_k / n;
    (*j)["ece_" + ks] = m.Ece();
    (*j)["mean_p_best_" + ks] = m.p_best / n;
    const double c1 = CoverageShare(m.coverage_count, m.coverage_1sigma);
    if (c1 >= 0) {
      (*j)["coverage_1sigma"] = c1;
      (*j)["coverage_2sigma"] = CoverageShare(m.coverage_count, m.coverage_2sigma);
    }
  }
  if (m.num_joint > 0) {
    const double n = m.num_joint;
    (*j)["num_joint_scenes"] = m.num_joint;
    (*j)["minJointADE_1"] = m.joint_ade_1 / n;
    (*j)["minJointFDE_1"] = m.joint_fde_1 / n;
    (*j)["minJointADE_" + ks] = m.joint_ade_k / n;
    (*j)["minJointFDE_" + ks] = m.joint_fde_k / n;
  }
}

ojson MetricsObject(const MetricSums& m, int k) {
  ojson j = ojson::object();
  PutMetrics(m, k, &j);
  return j;
}

ojson GroupObject(const std::map<std::string, MetricSums>& groups, int k) {
  ojson j = ojson::object();
  for (const auto& [name, m] : groups) j[name] = MetricsObject(m, k);
  return j;
}

}  // namespace

std::string SceneResultsJsonl(const EvalReport& r) {
  const std::string ks = std::to_string(r.k);
  std::string out;
  for (const SceneResult& s : r.scenes) {
    ojson j;
    j["scenario_id"] = s.scenario_id;
    j["layout"] = s.layout;
    j["interaction_mode"] = s.interaction_mode;
    j["rare_tag"] = s.rare_tag;
    j["minADE_1"] = s.k1.min_ade;
    j["minFDE_1"] = s.k1.min_fde;
    j["MR_1"] = s.k1.missed ? 1 : 0;
    j["minADE_" + ks] = s.kk.min_ade;
    j["minFDE_" + ks] = s.kk.min_fde;
    j["MR_" + ks] = s.kk.missed ? 1 : 0;
    j["brier_minFDE_" + ks] = s.kk.brier_min_fde;
    j["best_mode_" + ks] = s.kk.best_mode;
    j["p_best_" + ks] = s.kk.best_probability;
    if (s.jointk) {
      j["minJointADE_" + ks] = s.jointk->min_joint_ade;
      j["minJointFDE_" + ks] = s.jointk->min_joint_fde;
    }
    out += j.dump() + "\n";
  }
  return out;
}

std::string ReportJson(const EvalReport& r) {
  ojson j;
  j["source"] = r.source;
  j["k"] = r.k;
  j["targets"] = ToString(r.targets);
  PutMetrics(r.overall, r.k, &j);
  const MetricSums& m = r.overall;
  ojson bins = ojson::array();
  for (int b = 0; b < MetricSums::kCalibrationBins; ++b) {
    const int n = m.bin_count[b];
    ojson bin = {{"lo", static_cast<double>(b) / MetricSums::kCalibrationBins},
                 {"hi", static_cast<double>(b + 1) / MetricSums::kCalibrationBins},
                 {"n", n}};
    if (n > 0) {  // empty bins have no confidence or accuracy
      bin["confidence"] = m.bin_confidence[b] / n;
      bin["accuracy"] = m.bin_correct[b] / n;
    }
    bins.push_back(std::move(bin));
  }
  j["reliability_" + std::to_string(r.k)] = std::move(bins);
  if (!m.coverage_count.empty()) {
    ojson c1 = ojson::array(), c2 = ojson::array();
    for (size_t s = 0; s < m.coverage_count.size(); ++s) {
      const int n = std::max(m.coverage_count[s], 1);  // 0 where nothing was counted (count 0)
      c1.push_back(static_cast<double>(m.coverage_1sigma[s]) / n);
      c2.push_back(static_cast<double>(m.coverage_2sigma[s]) / n);
    }
    j["coverage_by_step"] = {{"dt_s", r.dt_s}, {"count", m.coverage_count}, {"1sigma", std::move(c1)},
                             {"2sigma", std::move(c2)}};
  }
  j["num_skipped"] = r.NumSkipped();
  j["num_excluded"] = r.excluded.size();
  j["num_skipped_sources"] = r.load.num_skipped;
  j["num_joint_incomplete"] = r.num_joint_incomplete;
  j["num_timing_mismatch"] = r.num_timing_mismatch;
  if (r.num_timing_mismatch > 0) j["timing_mismatch"] = r.timing_mismatch;
  j["by_layout"] = GroupObject(r.by_layout, r.k);
  j["by_interaction_mode"] = GroupObject(r.by_interaction_mode, r.k);
  j["rare"] = {{"yield_or_aggressive", MetricsObject(r.yield_or_aggressive, r.k)},
               {"tagged", MetricsObject(r.tagged_rare, r.k)},
               {"by_tag", GroupObject(r.by_rare_tag, r.k)}};
  ojson excluded = ojson::array();
  for (const auto& [id, reason] : r.excluded) excluded.push_back({{"scenario_id", id}, {"reason", reason}});
  j["excluded"] = std::move(excluded);
  ojson skipped = ojson::array();
  for (const auto& p : r.load.problems) skipped.push_back({{"path", p.path}, {"message", p.message}});
  j["skipped_sources"] = std::move(skipped);
  j["seconds"] = r.seconds;
  return j.dump();
}

std::string ReportTable(const EvalReport& r) {
  std::ostringstream out;
  const std::string ks = std::to_string(r.k);
  out << "predictions: " << r.source << "   K = " << r.k << "   targets: " << ToString(r.targets)
      << "   scenes scored: " << r.overall.num_scenes << " (" << r.overall.num_targets << " tracks)"
      << "   skipped: " << r.NumSkipped() << " (" << r.excluded.size() << " excluded, " << r.load.num_skipped
      << " unreadable sources)\n\n";
  const int name_w = 30;
  out << std::left << std::setw(name_w) << "group" << std::right << std::setw(7) << "tracks";
  for (const std::string& h : std::vector<std::string>{"minADE_1", "minFDE_1", "MR_1", "minADE_" + ks, "minFDE_" + ks, "MR_" + ks,
                               "brierFDE_" + ks, "jointADE_" + ks, "jointFDE_" + ks})
    out << std::setw(12) << h;
  out << "\n";
  auto row = [&](const std::string& name, const MetricSums& m) {
    out << std::left << std::setw(name_w) << name << std::right << std::setw(7) << m.num_targets << std::fixed
        << std::setprecision(3);
    if (m.num_targets > 0) {
      const double n = m.num_targets;
      for (double v : {m.ade_1 / n, m.fde_1 / n, m.missed_1 / n, m.ade_k / n, m.fde_k / n, m.missed_k / n,
                       m.brier_k / n})
        out << std::setw(12) << v;
    } else {
      for (int i = 0; i < 7; ++i) out << std::setw(12) << "-";
    }
    if (m.num_joint > 0)
      out << std::setw(12) << m.joint_ade_k / m.num_joint << std::setw(12) << m.joint_fde_k / m.num_joint;
    else
      out << std::setw(12) << "-" << std::setw(12) << "-";
    out << std::defaultfloat << "\n";
  };
  row("all", r.overall);
  for (const auto& [name, m] : r.by_layout) row("layout " + name, m);
  for (const auto& [name, m] : r.by_interaction_mode) row("mode " + name, m);
  row("rare: yield or aggressive", r.yield_or_aggressive);
  row("rare: tagged", r.tagged_rare);
  for (const auto& [name, m] : r.by_rare_tag) row("rare " + name, m);
  const MetricSums& m = r.overall;
  if (m.num_targets > 0) {
    out << "\ncalibration at K = " << ks << ": ece " << std::fixed << std::setprecision(3) << m.Ece()
        << ", mean p of the best mode " << m.p_best / m.num_targets;
    const double c1 = CoverageShare(m.coverage_count, m.coverage_1sigma);
    if (c1 >= 0) {
      out << "; covariance coverage 1/2 sigma (Gaussian 0.393 / 0.865, independent Laplace axes 0.524 / 0.862): all steps "
          << c1 << " / "
          << CoverageShare(m.coverage_count, m.coverage_2sigma);
      for (double s : {1.0, 3.0, 6.0}) {
        const size_t step = static_cast<size_t>(std::lround(s / r.dt_s)) - 1;
        if (step < m.coverage_count.size() && m.coverage_count[step] > 0)
          out << ", " << std::setprecision(0) << s << " s " << std::setprecision(3)
              << static_cast<double>(m.coverage_1sigma[step]) / m.coverage_count[step] << " / "
              << static_cast<double>(m.coverage_2sigma[step]) / m.coverage_count[step];
      }
    }
    out << std::defaultfloat << "\n";
  }
  if (r.overall.num_joint > 0)
    out << "\njoint metrics over " << r.overall.num_joint << " scenes with scored agents"
        << (r.num_joint_incomplete ? ", " + std::to_string(r.num_joint_incomplete) + " left out (incomplete)" : "")
        << "\n";
  for (const auto& [id, reason] : r.excluded) out << "excluded " << id << ": " << reason << "\n";
  return out.str();
}

}  // namespace cogdrive::eval
