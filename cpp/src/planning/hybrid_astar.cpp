#include "hybrid_astar.hpp"
#include "heading_cost_to_go.hpp"
#include "lattice_arc.hpp"
#include "rs_motion.hpp"

#include "sylva/core/error.hpp"

#include <ompl/base/ScopedState.h>
#include <ompl/base/spaces/SE2StateSpace.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <queue>
#include <unordered_map>
#include <utility>

namespace ob = ompl::base;

namespace sylva::planning::detail {

namespace {

// The same conversion as BasePlanner's, so the returned poses give exactly the checked states.
void setState(const Pose2& p, ob::State* s) { setSe2State(p, s); }

/// Obstacle-aware 2-D cost-to-go (the "holonomic with obstacles" heuristic): 8-connected
/// Dijkstra from the goal cells over the cells where some base position could carry a free
/// footprint. A cell is blocked only if no point in it can: its centre p is at most half a
/// cell diagonal h from any base q in it, and a free footprint at q keeps every obstacle
/// centre at least r_in - |c| from q (inscribed circle of radius r_in about the footprint
/// centre c); the checker's clearance is exact up to s = res/sqrt(2). So "blocked" iff
/// clearance(p) + s + h < r_in - |c|, and cells with a continuous free path are never
/// blocked: the heuristic never prunes an attainable node.
class Heuristic {
 public:
  Heuristic(const FootprintChecker& checker, const FootprintShape& shape, double cell_m,
            const std::vector<Pose2>& goals)
      : origin_(checker.minCorner()), cell_m_(cell_m) {
    const Eigen::Vector2d extent = checker.maxCorner() - checker.minCorner();
    nx_ = std::max(1, static_cast<int>(std::ceil(extent.x() / cell_m)));
    ny_ = std::max(1, static_cast<int>(std::ceil(extent.y() / cell_m)));
    const std::size_t n = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_);
    cost_.assign(n, std::numeric_limits<float>::infinity());
    std::vector<std::uint8_t> passable(n, 0);
    const double half_diag = cell_m * M_SQRT1_2;
    const double s = checker.resolution() * M_SQRT1_2;
    const double need = shape.inscribed_radius_m - shape.centre.norm();
    const Eigen::Vector2d lo = checker.minCorner();
    const Eigen::Vector2d hi = checker.maxCorner();
    for (int iy = 0; iy < ny_; ++iy) {
      for (int ix = 0; ix < nx_; ++ix) {
        const Eigen::Vector2d p = centre(ix, iy);
        const double to_border = std::min({p.x() - lo.x(), hi.x() - p.x(), p.y() - lo.y(), hi.y() - p.y()});
        const bool blocked = checker.clearance(p) + s + half_diag < need || to_border + half_diag < need;
        passable[index(ix, iy)] = blocked ? 0 : 1;
      }
    }
    using Item = std::pair<float, std::size_t>;
    std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
    for (const Pose2& g : goals) {
      int ix = 0, iy = 0;
      if (!cellOf(g.x, g.y, ix, iy)) continue;
      const std::size_t i = index(ix, iy);
      passable[i] = 1;  // goals are valid poses
      if (cost_[i] > 0.0f) {
        cost_[i] = 0.0f;
        open.emplace(0.0f, i);
      }
    }
    const auto diag = static_cast<float>(cell_m * M_SQRT2);
    const auto straight = static_cast<float>(cell_m);
    while (!open.empty()) {
      const auto [c, i] = open.top();
      open.pop();
      if (c > cost_[i]) continue;
      const int ix = static_cast<int>(i % static_cast<std::size_t>(nx_));
      const int iy = static_cast<int>(i / static_cast<std::size_t>(nx_));
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          if (dx == 0 && dy == 0) continue;
          const int jx = ix + dx, jy = iy + dy;
          if (jx < 0 || jy < 0 || jx >= nx_ || jy >= ny_) continue;
          const std::size_t j = index(jx, jy);
          if (!passable[j]) continue;
          const float nc = c + ((dx != 0 && dy != 0) ? diag : straight);
          if (nc < cost_[j]) {
            cost_[j] = nc;
            open.emplace(nc, j);
          }
        }
      }
    }
  }

  /// Cost-to-go at (x, y) in metres; +inf where no goal is reachable. One cell is taken off
  /// for the position inside the cell (keeps it close to admissible).
  double at(double x, double y) const {
    int ix = 0, iy = 0;
    if (!cellOf(x, y, ix, iy)) return std::numeric_limits<double>::infinity();
    return std::max(0.0, static_cast<double>(cost_[index(ix, iy)]) - cell_m_);
  }

 private:
  std::size_t index(int ix, int iy) const {
    return static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(ix);
  }
  Eigen::Vector2d centre(int ix, int iy) const { return origin_ + cell_m_ * Eigen::Vector2d(ix + 0.5, iy + 0.5); }
  bool cellOf(double x, double y, int& ix, int& iy) const {
    ix = static_cast<int>(std::floor((x - origin_.x()) / cell_m_));
    iy = static_cast<int>(std::floor((y - origin_.y()) / cell_m_));
    return ix >= 0 && iy >= 0 && ix < nx_ && iy < ny_;
  }

  Eigen::Vector2d origin_;
  double cell_m_;
  int nx_ = 0;
  int ny_ = 0;
  std::vector<float> cost_;
};

struct Node {
  Pose2 pose;
  double g = 0.0;
  int parent = -1;
  int direction = 0;  ///< of the primitive that reached it: +1, -1, 0 at the start
  bool closed = false;
};

}  // namespace

double GoalsByBound::reset(const Pose2& p) {
  heap_.clear();
  double nearest = std::numeric_limits<double>::infinity();
  for (std::size_t g = 0; g < goals_.size(); ++g) {
    const double e = std::hypot(goals_[g].x - p.x, goals_[g].y - p.y);
    nearest = std::min(nearest, e);
    heap_.emplace_back(std::max(e, rho_ * std::abs(wrapAngle(goals_[g].yaw_rad - p.yaw_rad))), g);
  }
  return nearest;
}

HybridAStarOutcome hybridAStar(const ob::SpaceInformationPtr& si, const FootprintChecker& checker,
                               const FootprintShape& shape, double turning_radius_m, const Pose2& start,
                               const std::vector<Pose2>& goals, const HybridAStarParams& params,
                               const std::function<bool()>& stop,
                               const std::function<bool(const std::vector<Pose2>&)>& on_first_solution) {
  HybridAStarOutcome out;
  if (goals.empty()) return out;
  const Heuristic heuristic(checker, shape, params.cell_m, goals);
  const Eigen::Vector2d origin = checker.minCorner();
  const double heading_bin = 2.0 * M_PI / params.headings;
  auto key = [&](const Pose2& p) -> std::int64_t {
    const auto ix = static_cast<std::int64_t>(std::floor((p.x - origin.x()) / params.cell_m));
    const auto iy = static_cast<std::int64_t>(std::floor((p.y - origin.y()) / params.cell_m));
    auto ih = static_cast<std::int64_t>(std::lround((wrapAngle(p.yaw_rad) + M_PI) / heading_bin));
    ih %= params.headings;
    return (iy * 1000003LL + ix) * params.headings + ih;
  };

  std::vector<ob::ScopedState<>> goal_states;
  goal_states.reserve(goals.size());
  for (const Pose2& g : goals) {
    goal_states.emplace_back(si->getStateSpace());
    setState(g, goal_states.back().get());
  }
  ob::ScopedState<> from(si->getStateSpace());
  ob::ScopedState<> to(si->getStateSpace());

  std::vector<Node> nodes;
  std::unordered_map<std::int64_t, int> index_of;
  using Item = std::pair<double, int>;  // (f, node)
  std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
  // h: the 2-D cost-to-go, and once built (params.heading_cost_after) the larger of it and
  // the heading-aware one; +inf where the 2-D one says no goal is reachable.
  std::optional<HeadingCostToGo> coarse;
  auto hAt = [&](const Pose2& p, int direction) {
    const double h2 = heuristic.at(p.x, p.y);
    return coarse ? std::max(h2, coarse->at(p, direction)) : h2;
  };
  const double h0 = hAt(start, 0);
  if (!std::isfinite(h0)) {
    out.exhausted = true;  // no goal is reachable even for a point with the footprint's inscribed disc
    return out;
  }
  nodes.push_back({start, 0.0, -1, 0, false});
  index_of[key(start)] = 0;
  const double w = params.heuristic_weight;
  open.emplace(w * h0, 0);

  // The cost to beat: the best own solution's, else the given bound (infinite by default).
  const bool bounded = std::isfinite(params.cost_bound);
  auto bestCost = [&]() { return out.found ? out.cost : params.cost_bound; };
  // A solution: the lattice path to `node` plus the free shot to `goal` (search cost `cost`).
  std::size_t expansions_at_first = 0;
  auto finish = [&](int node, std::size_t goal, double cost) {
    std::vector<Pose2> rev;
    for (int n = node; n >= 0; n = nodes[static_cast<std::size_t>(n)].parent) rev.push_back(nodes[static_cast<std::size_t>(n)].pose);
    out.poses.assign(rev.rbegin(), rev.rend());
    out.poses.push_back(goals[goal]);
    out.goal_index = goal;
    out.cost = cost;
    if (!out.found) {
      out.found = true;
      out.first_poses = out.poses;
      out.first_cost = cost;
      expansions_at_first = out.expansions;
      out.first_expansions = out.expansions;
      if (on_first_solution && !on_first_solution(out.poses)) out.stopped_at_first = true;
    } else {
      ++out.improvements;
    }
  };
  // Improvement phase: how many more expansions after the first solution.
  auto improvementOver = [&]() {
    if (bounded && !out.found) return out.expansions >= params.improve_expansions;
    if (!out.found) return false;
    if (params.improve_expansions == 0) return true;
    return out.expansions - expansions_at_first >= std::max(params.improve_expansions, expansions_at_first);
  };

  const double kappa = 1.0 / turning_radius_m;
  const auto* rs_space = dynamic_cast<const ob::ReedsSheppStateSpace*>(si->getStateSpace().get());
  require(rs_space != nullptr, "hybridAStar: the state space must be a Reeds-Shepp space");
  // An analytic shot costs what the lattice charges: its length plus switch_cost_m for every
  // change of driving direction in it and where it leaves the node's own direction. Without
  // the cusp costs a shot's short back-and-forth pieces (a Reeds-Shepp curve to a pose beside
  // or behind the node) were free, and a solution of many cusps ended the search as if it
  // were the cheapest.
  auto shotCost = [&](const Node& n, std::size_t g) {
    const ob::ReedsSheppStateSpace::ReedsSheppPath rs = rs_space->reedsShepp(from.get(), goal_states[g].get());
    const RsDirections d = rsDirections(rs, turning_radius_m);
    const int cusps = d.cusps + (n.direction != 0 && d.first != 0 && d.first != n.direction ? 1 : 0);
    return rs.length() * turning_radius_m + params.switch_cost_m * cusps;
  };
  GoalsByBound by_bound(goals, turning_radius_m);
  std::vector<std::pair<double, std::size_t>> shots;
  while (!open.empty()) {
    if ((out.expansions & 31u) == 0 && stop()) return out;  // with a solution: the best so far
    if (improvementOver()) return out;
    if (params.heading_cost_after > 0 && !bounded && out.expansions == params.heading_cost_after &&
        out.heading_cost_states == 0) {
      // A search this long is in a pocket or facing away from its goals: the coarse table
      // (about as much CPU as this many expansions) and every open node again with it. Not for a
      // bounded search (a direct curve exists, only a cheaper path is looked for): there the
      // table cost more than it saved (the planning eval's alley rows).
      HeadingCostToGoParams cp;
      cp.cell_m = 2.0 * params.cell_m;
      cp.footprint_margin_m = 0.5 * params.cell_m;
      cp.switch_cost_m = params.switch_cost_m;
      cp.reverse_factor = params.reverse_factor;
      coarse.emplace(checker, shape, turning_radius_m, start, goals, cp);
      out.heading_cost_states = std::max<std::size_t>(1, coarse->settled());
      if (coarse->usable()) {
        open = {};
        for (std::size_t i = 0; i < nodes.size(); ++i) {
          if (!nodes[i].closed) open.emplace(nodes[i].g + w * hAt(nodes[i].pose, nodes[i].direction), static_cast<int>(i));
        }
        if (open.empty()) break;
      } else {
        coarse.reset();  // the coarse lattice does not connect the start: the 2-D cost-to-go alone
      }
    }
    const auto [f, ni] = open.top();
    open.pop();
    Node& node_ref = nodes[static_cast<std::size_t>(ni)];
    if (node_ref.closed) continue;
    if (out.found || bounded) {
      // No cheaper solution through this node (g + h, h the 2-D cost-to-go, close to a lower
      // bound) nor, with w = 1 and the open list in g + h order, through any other open node
      // (they all have f >= this one's). With the heading-aware guide the order is not that
      // of a lower bound: the node is dropped, the others are still tried.
      const double bound = node_ref.g + heuristic.at(node_ref.pose.x, node_ref.pose.y);
      if (bound >= bestCost() - 1e-9) {
        if (w <= 1.0 && !coarse) return out;
        continue;
      }
    }
    node_ref.closed = true;
    const Node node = node_ref;  // copy: `nodes` may reallocate below
    ++out.expansions;

    // Analytic expansion: the Reeds-Shepp curves to the shot_goals goals of the lowest shot
    // cost, cheapest first; a free one is a solution. The goals are taken in increasing
    // lower bound of their curve's length (GoalsByBound) until that bound alone exceeds the
    // shot_goals-th lowest cost (a shot costs at least its curve's length), so the chosen
    // ones are the cheapest of all goals. The Euclidean nearest alone would not do: the candidates at one position
    // differ only in heading and tie in distance, so the shots would go to the first few
    // headings of the nearest position, whatever the node's own heading, and a search in the
    // open would keep expanding (and end on a curve of many cusps) while a straight shot to a
    // well-turned candidate was free.
    if (by_bound.reset(node.pose) <= params.shot_radius_m ||
        (out.expansions - 1) % static_cast<std::size_t>(std::max(1, params.shot_every)) == 0) {
      const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(std::max(1, params.shot_goals)), goals.size());
      shots.clear();
      setState(node.pose, from.get());
      by_bound.order();
      for (; !by_bound.empty(); by_bound.pop()) {
        const auto [e, g] = by_bound.top();
        if (shots.size() >= k && e >= shots.back().first) break;
        shots.emplace_back(shotCost(node, g), g);
        std::sort(shots.begin(), shots.end());
        if (shots.size() > k) shots.pop_back();
      }
      for (const auto& [c, g] : shots) {
        if (node.g + c >= bestCost() - 1e-9) break;  // sorted: no cheaper shot here
        if (si->checkMotion(from.get(), goal_states[g].get())) {
          finish(ni, g, node.g + c);
          if (out.stopped_at_first) return out;
          if (params.improve_expansions == 0 && !bounded) return out;
          break;  // the cheapest free shot from this node
        }
      }
    }

    setState(node.pose, from.get());
    for (int dir = 1; dir >= -1; dir -= 2) {
      for (int turn = -1; turn <= 1; ++turn) {
        const Pose2 next = alongArc(node.pose, params.step_m * dir, turn * kappa);
        const double h = hAt(next, dir);
        if (!std::isfinite(h)) continue;
        double g = node.g + params.step_m * (dir < 0 ? params.reverse_factor : 1.0);
        if (node.direction != 0 && node.direction != dir) g += params.switch_cost_m;
        const std::int64_t kk = key(next);
        const auto it = index_of.find(kk);
        if (it != index_of.end()) {
          const Node& other = nodes[static_cast<std::size_t>(it->second)];
          if (other.closed || other.g <= g + 1e-9) continue;
        }
        setState(next, to.get());
        if (!si->checkMotion(from.get(), to.get())) continue;
        if (it != index_of.end()) {
          Node& other = nodes[static_cast<std::size_t>(it->second)];
          other = {next, g, ni, dir, false};
          open.emplace(g + w * h, it->second);
        } else {
          const int id = static_cast<int>(nodes.size());
          nodes.push_back({next, g, ni, dir, false});
          index_of.emplace(kk, id);
          open.emplace(g + w * h, id);
        }
      }
    }
  }
  out.exhausted = !out.found;
  return out;
}

}  // namespace sylva::planning::detail
