// The local tree-detection pipeline on simulated machine scans: per stand (density x
// clutter) an alley stand; the simulated HEAP stands in the alley 2.5-4 m before a target tree
// beside it; scanAndDetect turns the cabin +-30 deg while the two cabin VLP-16 scan (machine
// body in the beams), stitches from the joint state, self-filters, detects the 6 x 6 m patch.
// Scoring as python/sylva/evaluation/detection.py (machine patches): truth = stems with base in
// the patch >= 0.3 m from its border that the map sees (>= 30 points within 5 cm of the true
// surface at 0.5-3 m above the base); match <= 0.5 m; DBH over stems >= 0.15 m, "seen on half
// the circumference" = arc coverage (36 bins) of map points within 3 cm of the true circle at
// 1.2-1.4 m >= 0.5. Prints JSON.
//   bench_detection_machine DENSITIES CLUTTERS PATCHES_PER_STAND SEED   (e.g. 0.06,0.12 low,medium 3 1)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "sylva/core/logging.hpp"
#include "sylva/perception/machine_sweep.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::perception;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  return out;
}

struct Scores {
  int tp = 0, fp = 0, fn = 0, unseen = 0, timeouts = 0, sweeps = 0;
  std::vector<double> pos, dbh, dbh_all, cpu, wall;
  void add(const Scores& o) {
    tp += o.tp; fp += o.fp; fn += o.fn; unseen += o.unseen; timeouts += o.timeouts; sweeps += o.sweeps;
    pos.insert(pos.end(), o.pos.begin(), o.pos.end());
    dbh.insert(dbh.end(), o.dbh.begin(), o.dbh.end());
    dbh_all.insert(dbh_all.end(), o.dbh_all.begin(), o.dbh_all.end());
    cpu.insert(cpu.end(), o.cpu.begin(), o.cpu.end());
    wall.insert(wall.end(), o.wall.begin(), o.wall.end());
  }
  static std::string num(const std::vector<double>& v, bool rms) {
    if (v.empty()) return "null";
    double s = 0;
    for (double x : v) s += rms ? x * x : x;
    s /= static_cast<double>(v.size());
    char b[32];
    std::snprintf(b, sizeof(b), "%.4f", rms ? std::sqrt(s) : s);
    return b;
  }
  std::string json() const {
    char b[640];
    std::snprintf(b, sizeof(b),
                  "{\"true_positives\": %d, \"false_positives\": %d, \"false_negatives\": %d, \"recall\": %.4f, "
                  "\"precision\": %.4f, \"unseen_true_stems\": %d, \"recall_all\": %.4f, \"position_error_m\": %s, "
                  "\"dbh_rmse_m\": %s, \"dbh_bias_m\": %s, \"dbh_count\": %zu, \"dbh_rmse_all_m\": %s, "
                  "\"dbh_bias_all_m\": %s, \"dbh_count_all\": %zu, \"sweeps\": %d, \"sweep_timeouts\": %d, "
                  "\"detect_wall_mean_s\": %s, \"detect_cpu_mean_s\": %s}",
                  tp, fp, fn, tp / std::max(1.0, double(tp + fn)), tp / std::max(1.0, double(tp + fp)), unseen,
                  tp / std::max(1.0, double(tp + fn + unseen)), num(pos, false).c_str(), num(dbh, true).c_str(),
                  num(dbh, false).c_str(), dbh.size(), num(dbh_all, true).c_str(), num(dbh_all, false).c_str(),
                  dbh_all.size(), sweeps, timeouts, num(wall, false).c_str(), num(cpu, false).c_str());
    return b;
  }
};

// Map points near the true stem: count within 5 cm of its surface at 0.5-3 m, and the arc
// coverage at 1.2-1.4 m (points within 3 cm of the circle).
void visibility(const std::vector<Eigen::Vector3d>& pts, const sim::TreeTruth& t, int& count, double& coverage) {
  const double r = 0.5 * t.dbh_m;
  const Eigen::Vector2d lean = (t.breast_height_center.head<2>() - t.position) / 1.3;
  count = 0;
  std::vector<char> bins(36, 0);
  for (const auto& p : pts) {
    const double h = p.z() - t.base_z;
    if (h < 0.5 || h > 3.0) continue;
    const Eigen::Vector2d axis = t.position + lean * h;
    const Eigen::Vector2d d = p.head<2>() - axis;
    const double e = std::abs(d.norm() - r);
    if (e <= 0.05) ++count;
    if (h >= 1.2 && h <= 1.4 && e <= 0.03) {
      const int b = static_cast<int>(std::floor((std::atan2(d.y(), d.x()) + kPi) / (2 * kPi) * 36)) % 36;
      bins[static_cast<std::size_t>(b)] = 1;
    }
  }
  coverage = static_cast<double>(std::count(bins.begin(), bins.end(), 1)) / 36.0;
}

double cpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

int main(int argc, char** argv) {
  const auto densities = split(argc > 1 ? argv[1] : "0.06,0.12,0.2");
  const auto clutters = split(argc > 2 ? argv[2] : "low,medium,high");
  const int per_stand = argc > 3 ? std::atoi(argv[3]) : 3;
  const int seed = argc > 4 ? std::atoi(argv[4]) : 1;
  setLogLevel(LogLevel::Warning);
  const double size = 30.0, yc = 15.0;
  std::mt19937 rng(static_cast<unsigned>(seed));
  Scores total, medium;
  std::string stands_json;
  const double cpu0 = cpuSeconds();
  int k = 0;
  for (const auto& ds : densities)
    for (const auto& cl : clutters) {
      sim::ForestConfig fc;
      fc.size_x_m = size;
      fc.size_y_m = size;
      fc.density_trees_per_m2 = std::atof(ds.c_str());
      fc.layout = "alley";
      fc.alley_width_m = 4.0;
      fc.applyClutterLevel(cl);
      fc.seed = seed * 1000 + k++;
      auto world = std::make_shared<const sim::ForestWorld>(sim::ForestWorld::generate(fc));
      const auto& trees = world->trees();
      std::vector<std::size_t> cand;
      for (std::size_t i = 0; i < trees.size(); ++i) {
        const double lat = std::abs(trees[i].position.y() - yc);
        if (lat >= 2.0 && lat <= 4.5 && trees[i].position.x() >= 7.0 && trees[i].position.x() <= size - 4.0) cand.push_back(i);
      }
      std::shuffle(cand.begin(), cand.end(), rng);
      Scores st;
      std::uniform_real_distribution<double> along(2.5, 4.0);
      std::normal_distribution<double> noise(0.0, 0.1);
      for (int p = 0; p < per_stand && p < static_cast<int>(cand.size()); ++p) {
        const auto& target = trees[cand[static_cast<std::size_t>(p)]];
        sim::SimulatedMachineConfig mc;
        mc.start_x_m = target.position.x() - along(rng);
        mc.start_y_m = yc;
        mc.terrain_size_m = 30.0;
        mc.seed = static_cast<std::int64_t>(rng() % 100000);
        sim::SimulatedMachine machine(mc, machine::HeapKinematicsConfig{}, world);
        const Eigen::Vector2d expected = target.position + Eigen::Vector2d(noise(rng), noise(rng));
        SweepDetectionResult r = scanAndDetect(machine, machine.kinematics(), expected);
        ++st.sweeps;
        if (r.sweep_status == SweepStatus::Timeout) ++st.timeouts;
        if (r.sweep_status != SweepStatus::Ok && r.sweep_status != SweepStatus::Timeout) continue;
        st.wall.push_back(r.detect_time_s);
        st.cpu.push_back(r.detect_cpu_s);
        std::vector<Eigen::Vector3d> pts;
        for (std::size_t i = 0; i < r.local_map.size(); ++i)
          pts.push_back(r.map_T_local * (r.local_map.point(i) + r.local_map.origin()));
        auto inner = [&](const Eigen::Vector2d& q) { return ((q - expected).cwiseAbs().array() <= 2.7).all(); };
        std::vector<const sim::TreeTruth*> truth;
        std::vector<double> cover;
        int unseen_here = 0;
        for (const auto& t : trees) {
          if (!inner(t.position)) continue;
          int c = 0;
          double cov = 0;
          visibility(pts, t, c, cov);
          if (c >= 30) {
            truth.push_back(&t);
            cover.push_back(cov);
          } else {
            ++st.unseen;
            ++unseen_here;
          }
        }
        std::vector<const TreeDetection*> dets;
        for (const auto& d : r.trees_in_map)
          if (inner(d.position.head<2>())) dets.push_back(&d);
        // Greedy nearest matching within 0.5 m.
        struct Pair { double d; std::size_t i, j; };
        std::vector<Pair> pairs;
        for (std::size_t i = 0; i < dets.size(); ++i)
          for (std::size_t j = 0; j < truth.size(); ++j) {
            const double d = (dets[i]->position.head<2>() - truth[j]->position).norm();
            if (d <= 0.5) pairs.push_back({d, i, j});
          }
        std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) { return a.d < b.d; });
        std::vector<char> ud(dets.size(), 0), ut(truth.size(), 0);
        int tp = 0;
        std::string perr, derr;
        for (const auto& pr : pairs) {
          if (ud[pr.i] || ut[pr.j]) continue;
          ud[pr.i] = ut[pr.j] = 1;
          ++tp;
          st.pos.push_back(pr.d);
          perr += (perr.empty() ? "" : ", ") + std::to_string(pr.d);
          if (truth[pr.j]->dbh_m >= 0.15 && std::isfinite(dets[pr.i]->dbh_m)) {
            const double e = dets[pr.i]->dbh_m - truth[pr.j]->dbh_m;
            derr += std::string(derr.empty() ? "" : ", ") + "[" + std::to_string(e) + ", " + std::to_string(cover[pr.j]) + "]";
            st.dbh_all.push_back(e);
            if (cover[pr.j] >= 0.5) st.dbh.push_back(e);
          }
        }
        st.tp += tp;
        st.fp += static_cast<int>(dets.size()) - tp;
        st.fn += static_cast<int>(truth.size()) - tp;
        // One JSON line per patch on stderr, so that a partial run can be pooled.
        std::fprintf(stderr,
                     "{\"density\": %s, \"clutter\": \"%s\", \"patch\": %d, \"seen\": %zu, \"tp\": %d, \"fp\": %d, "
                     "\"fn\": %d, \"unseen\": %d, \"sweep\": \"%s\", \"position_errors_m\": [%s], "
                     "\"dbh_errors_m_coverage\": [%s], \"detect_s\": %.3f, \"detect_cpu_s\": %.3f, \"scans\": %zu, "
                     "\"map_points\": %zu, \"self_filtered\": %zu}\n",
                     ds.c_str(), cl.c_str(), p, truth.size(), tp, static_cast<int>(dets.size()) - tp,
                     static_cast<int>(truth.size()) - tp, unseen_here, sweepStatusName(r.sweep_status), perr.c_str(),
                     derr.c_str(), r.detect_time_s, r.detect_cpu_s, r.assembly.scans, r.local_map.size(),
                     r.self_filtered_points);
      }
      total.add(st);
      if (cl == "medium") medium.add(st);
      stands_json += std::string(stands_json.empty() ? "" : ", ") + "{\"density_trees_per_m2\": " + ds + ", \"clutter\": \"" +
                     cl + "\", \"machine_patches\": " + st.json() + "}";
    }
  std::printf("{\"bench\": \"detection_machine\", \"cpu_s\": %.1f, \"machine_patches\": %s, "
              "\"machine_patches_medium_clutter\": %s, \"stands\": [%s]}\n",
              cpuSeconds() - cpu0, total.json().c_str(), medium.json().c_str(), stands_json.c_str());
  return 0;
}
