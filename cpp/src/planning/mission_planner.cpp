#include "sylva/planning/mission_planner.hpp"

#include <algorithm>
#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/core/logging.hpp"

namespace sylva::planning {

void MissionPlannerConfig::validate() const {
  require(order == "operator" || order == "optimized",
          "MissionPlannerConfig.order must be 'operator' or 'optimized' (got '" + order + "')");
  require(exact_max_trees >= 0 && exact_max_trees <= 16, "MissionPlannerConfig.exact_max_trees must be in [0, 16]");
  require(std::isfinite(cost_time_budget_s) && cost_time_budget_s > 0.0,
          "MissionPlannerConfig.cost_time_budget_s must be > 0");
  BasePlannerConfig probe = planner;
  probe.planner = cost_planner;
  probe.validate();  // names an unknown cost_planner
  planner.validate();
}

MissionPlanner::MissionPlanner(const machine::MachineModel& model, const MissionPlannerConfig& config)
    : model_(model), config_(config), approach_(model, config.planner.approach) {
  model_.validate();
  config_.validate();
}

double MissionPlanner::orderCost(const std::vector<std::vector<double>>& cost, const std::vector<std::size_t>& order) {
  double total = 0.0;
  std::size_t prev = 0;
  for (std::size_t t : order) {
    total += cost[prev][t + 1];
    prev = t + 1;
  }
  return total;
}

std::vector<std::size_t> MissionPlanner::solveOrder(const std::vector<std::vector<double>>& cost,
                                                    std::string& method) const {
  const std::size_t n = cost.empty() ? 0 : cost.size() - 1;
  std::vector<std::size_t> order;
  if (n == 0) {
    method = "exact";
    return order;
  }
  const double inf = std::numeric_limits<double>::infinity();
  if (n <= static_cast<std::size_t>(config_.exact_max_trees)) {
    // Held-Karp over subsets: dp[S][j] = cheapest path from the start through S ending at j.
    method = "exact";
    const std::size_t full = (std::size_t{1} << n);
    std::vector<double> dp(full * n, inf);
    std::vector<int> parent(full * n, -1);
    for (std::size_t j = 0; j < n; ++j) dp[(std::size_t{1} << j) * n + j] = cost[0][j + 1];
    for (std::size_t s = 1; s < full; ++s) {
      for (std::size_t j = 0; j < n; ++j) {
        if (!(s & (std::size_t{1} << j))) continue;
        const double base = dp[s * n + j];
        if (!std::isfinite(base)) continue;
        for (std::size_t k = 0; k < n; ++k) {
          if (s & (std::size_t{1} << k)) continue;
          const std::size_t t = s | (std::size_t{1} << k);
          const double c = base + cost[j + 1][k + 1];
          if (c < dp[t * n + k]) {
            dp[t * n + k] = c;
            parent[t * n + k] = static_cast<int>(j);
          }
        }
      }
    }
    std::size_t best_j = 0;
    for (std::size_t j = 1; j < n; ++j) {
      if (dp[(full - 1) * n + j] < dp[(full - 1) * n + best_j]) best_j = j;
    }
    if (std::isfinite(dp[(full - 1) * n + best_j])) {
      std::size_t s = full - 1;
      int j = static_cast<int>(best_j);
      while (j >= 0) {
        order.push_back(static_cast<std::size_t>(j));
        const int pj = parent[s * n + static_cast<std::size_t>(j)];
        s &= ~(std::size_t{1} << static_cast<std::size_t>(j));
        j = pj;
      }
      std::reverse(order.begin(), order.end());
      return order;
    }
    // No finite tour: fall through to the heuristic, which always returns an order.
  }
  method = "nearest_neighbour+2opt";
  std::vector<bool> used(n, false);
  std::size_t cur = 0;
  for (std::size_t step = 0; step < n; ++step) {
    std::size_t best = n;
    for (std::size_t k = 0; k < n; ++k) {
      if (used[k]) continue;
      if (best == n || cost[cur][k + 1] < cost[cur][best + 1]) best = k;
    }
    used[best] = true;
    order.push_back(best);
    cur = best + 1;
  }
  // 2-opt on the open path (costs may be asymmetric: evaluate each reversal in full).
  double best_cost = orderCost(cost, order);
  bool improved = true;
  for (int iter = 0; improved && iter < 1000; ++iter) {
    improved = false;
    for (std::size_t i = 0; i + 1 < n; ++i) {
      for (std::size_t k = i + 1; k < n; ++k) {
        std::vector<std::size_t> cand = order;
        std::reverse(cand.begin() + static_cast<std::ptrdiff_t>(i), cand.begin() + static_cast<std::ptrdiff_t>(k) + 1);
        const double c = orderCost(cost, cand);
        if (c + 1e-9 < best_cost) {
          best_cost = c;
          order.swap(cand);
          improved = true;
        }
      }
    }
  }
  return order;
}

MissionPlan MissionPlanner::plan(const mapping::GridMap& map, const Pose2& start,
                                 const std::vector<Eigen::Vector2d>& trees) const {
  const FootprintChecker checker(map, config_.planner.occupancy);
  return plan(checker, start, trees);
}

MissionPlan MissionPlanner::plan(const FootprintChecker& checker, const Pose2& start,
                                 const std::vector<Eigen::Vector2d>& trees) const {
  Stopwatch watch;
  MissionPlan mission;
  for (const auto& t : trees) require(t.allFinite(), "MissionPlanner.plan: tree positions must be finite");
  BasePlannerConfig cost_cfg = config_.planner;
  cost_cfg.planner = config_.cost_planner;
  cost_cfg.time_budget_s = config_.cost_time_budget_s;
  BasePlanner cost_planner(model_, cost_cfg);
  BasePlanner leg_planner(model_, config_.planner);
  cost_planner.approachPoseGenerator() = approach_;
  leg_planner.approachPoseGenerator() = approach_;
  cost_planner.setContactChecker(contact_checker_);
  leg_planner.setContactChecker(contact_checker_);
  cost_planner.setBodyCheck(body_check_);
  leg_planner.setBodyCheck(body_check_);

  // Candidate trees: those with an approach pose and a path from the start.
  std::vector<std::size_t> active;
  std::vector<Pose2> anchor;
  std::vector<double> from_start;
  for (std::size_t i = 0; i < trees.size(); ++i) {
    PlanResult r = cost_planner.plan(checker, start, trees[i]);
    // The cost planner's short budget decides only the costs, never that a tree is dropped:
    // a tree whose approach needs a manoeuvre through a narrow passage gets the leg planner's
    // full budget before it is skipped (measured: 2 of 11 benchmark seeds lost a reachable
    // tree to RRT-Connect's 0.5 s from the start). A tree proven unreachable is not retried.
    if (r.status == PlanStatus::NoPath && !r.proven_unreachable) r = leg_planner.plan(checker, start, trees[i]);
    if (r.success()) {
      active.push_back(i);
      anchor.push_back(r.approach_pose);
      from_start.push_back(r.d_final_m);
    } else {
      mission.skipped.push_back({i, trees[i], std::string(toString(r.status)) + ": " + r.message});
    }
  }
  const std::size_t n = active.size();
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<std::vector<double>> cost(n + 1, std::vector<double>(n + 1, inf));
  for (std::size_t j = 0; j < n; ++j) cost[0][j + 1] = from_start[j];
  // The operator's order only needs consecutive legs for its estimate; optimising needs all.
  const bool full_matrix = config_.order == "optimized";
  {
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t j = 0; j < n; ++j) {
        if (i == j || (!full_matrix && j != i + 1)) continue;
        const PlanResult r = cost_planner.plan(checker, anchor[i], trees[active[j]], start.yaw_rad);
        if (r.success()) cost[i + 1][j + 1] = r.d_final_m;
      }
    }
  }
  std::vector<std::size_t> operator_order(n);
  for (std::size_t k = 0; k < n; ++k) operator_order[k] = k;
  mission.estimated_operator_length_m = orderCost(cost, operator_order);
  std::vector<std::size_t> order = operator_order;
  if (config_.order == "optimized") {
    order = solveOrder(cost, mission.method);
  } else {
    mission.method = "operator";
  }
  mission.estimated_length_m = orderCost(cost, order);

  // Final legs, planned in sequence from where the previous leg ended. Every tree was found
  // reachable from the start, so a later leg plans first to the candidates around the
  // start's heading (BasePlanner::plan's reference heading), as the mission's drive does.
  Pose2 pose = start;
  for (std::size_t k : order) {
    const std::size_t tree = active[k];
    PlanResult r = leg_planner.plan(checker, pose, trees[tree], start.yaw_rad);
    if (!r.success()) {
      mission.skipped.push_back({tree, trees[tree], std::string(toString(r.status)) + " (in sequence): " + r.message});
      continue;
    }
    pose = r.approach_pose;
    mission.total_length_m += r.d_final_m;
    mission.order.push_back(tree);
    mission.legs.push_back(std::move(r));
  }
  std::sort(mission.skipped.begin(), mission.skipped.end(),
            [](const SkippedTree& a, const SkippedTree& b) { return a.index < b.index; });
  mission.time_s = watch.elapsedSeconds();
  return mission;
}

}  // namespace sylva::planning
