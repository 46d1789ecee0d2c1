#include "start_escape.hpp"
#include "lattice_arc.hpp"

#include <algorithm>
#include <cmath>
#include <queue>
#include <unordered_map>
#include <utility>

namespace sylva::planning::detail {

namespace {

struct EscapeNode {
  Pose2 pose;
  double cost = 0.0;    ///< length + cusp costs
  double length = 0.0;  ///< driven length
  int parent = -1;
  int direction = 0;  ///< of the primitive that reached it (+1 / -1; 0 at the start)
  double curvature = 0.0;
  bool closed = false;
};

}  // namespace

StartEscape findStartEscape(const FootprintChecker& drive, const FootprintChecker& contact, const FootprintShape& shape,
                            double rho, const Pose2& start, const StartEscapeParams& params) {
  StartEscape out;
  const Polygon2 at_start = shape.polygon.transformed(start);
  if (!drive.isInsideMap(at_start)) return out;
  // The clearance is needed only up to the escape's length: no pose of it is farther away.
  out.start_clearance_m = contact.footprintClearance(at_start, params.max_length_m);
  out.start_contact_free = out.start_clearance_m > 0.0;
  if (!out.start_contact_free) return out;
  // A pose the escape may pass: inside the map and no nearer the real obstacles than the
  // machine already stands (a turn that brings a corner closer to a trunk while the side
  // leaves the margin is refused).
  auto passable = [&](const Pose2& q) {
    const Polygon2 placed = shape.polygon.transformed(q);
    if (!drive.isInsideMap(placed)) return false;
    const double c = contact.footprintClearance(placed, out.start_clearance_m);
    return c >= out.start_clearance_m - 1e-9;
  };

  const int dense_steps = std::max(1, static_cast<int>(std::ceil(params.step_m / params.dense_step_m - 1e-9)));
  const int subdivision =
      std::max(1, static_cast<int>(std::ceil(params.step_m / dense_steps / params.check_step_m - 1e-9)));
  const int samples = dense_steps * subdivision;
  auto sampleAt = [&](const EscapeNode& from, int dir, double k, int j) {
    return alongArc(from.pose, dir * params.step_m * static_cast<double>(j) / samples, k);
  };

  // Nodes are merged per (x, y, heading) cell: a third of the primitive and 5 degrees.
  const double cell = params.step_m / 3.0;
  constexpr int kHeadings = 72;
  auto key = [&](const Pose2& p) -> std::int64_t {
    const auto ix = static_cast<std::int64_t>(std::floor((p.x - start.x) / cell));
    const auto iy = static_cast<std::int64_t>(std::floor((p.y - start.y) / cell));
    auto ih = static_cast<std::int64_t>(std::lround((wrapAngle(p.yaw_rad) + M_PI) / (2.0 * M_PI / kHeadings)));
    ih %= kHeadings;
    return ((iy + 100000) * 200003LL + (ix + 100000)) * kHeadings + ih;
  };
  std::vector<EscapeNode> nodes{{start, 0.0, 0.0, -1, 0, 0.0, false}};
  std::unordered_map<std::int64_t, int> index_of{{key(start), 0}};
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
  open.emplace(0.0, 0);
  const double kappa = 1.0 / rho;
  int goal = -1;
  while (!open.empty()) {
    const int ni = open.top().second;
    open.pop();
    if (nodes[static_cast<std::size_t>(ni)].closed) continue;
    nodes[static_cast<std::size_t>(ni)].closed = true;
    const EscapeNode node = nodes[static_cast<std::size_t>(ni)];
    ++out.expansions;
    if (ni != 0 && drive.isFree(shape, node.pose)) {
      goal = ni;
      break;
    }
    if (node.length + params.step_m > params.max_length_m + 1e-9) continue;
    for (int dir = 1; dir >= -1; dir -= 2) {
      for (int turn = -1; turn <= 1; ++turn) {
        const double k = turn * kappa;
        const Pose2 next = sampleAt(node, dir, k, samples);
        double cost = node.cost + params.step_m;
        if (node.direction != 0 && node.direction != dir) cost += params.cusp_cost_m;
        const std::int64_t kk = key(next);
        const auto it = index_of.find(kk);
        if (it != index_of.end()) {
          const EscapeNode& other = nodes[static_cast<std::size_t>(it->second)];
          if (other.closed || other.cost <= cost + 1e-9) continue;
        }
        bool ok = true;
        for (int j = 1; ok && j <= samples; ++j) ok = passable(sampleAt(node, dir, k, j));
        if (!ok) continue;
        const EscapeNode child{next, cost, node.length + params.step_m, ni, dir, k, false};
        if (it != index_of.end()) {
          nodes[static_cast<std::size_t>(it->second)] = child;
          open.emplace(cost, it->second);
        } else {
          index_of.emplace(kk, static_cast<int>(nodes.size()));
          open.emplace(cost, static_cast<int>(nodes.size()));
          nodes.push_back(child);
        }
      }
    }
  }
  if (goal < 0) return out;

  std::vector<int> chain;
  for (int n = goal; n > 0; n = nodes[static_cast<std::size_t>(n)].parent) chain.push_back(n);
  std::reverse(chain.begin(), chain.end());
  std::vector<PathSegment> segments;
  for (const int n : chain) {
    const EscapeNode& child = nodes[static_cast<std::size_t>(n)];
    const EscapeNode& parent = nodes[static_cast<std::size_t>(child.parent)];
    PathSegment piece;
    piece.direction = child.direction;
    piece.poses.push_back(parent.pose);
    // The dense poses are check samples, computed with the same arithmetic.
    for (int j = subdivision; j <= samples; j += subdivision) {
      piece.poses.push_back(sampleAt(parent, child.direction, child.curvature, j));
    }
    segments = joinSegments(std::move(segments), {piece});
  }
  out.found = true;
  out.segments = std::move(segments);
  out.end = nodes[static_cast<std::size_t>(goal)].pose;
  out.length_m = nodes[static_cast<std::size_t>(goal)].length;
  return out;
}

std::vector<PathSegment> joinSegments(std::vector<PathSegment> first, const std::vector<PathSegment>& rest) {
  for (const PathSegment& s : rest) {
    if (s.poses.empty()) continue;
    if (!first.empty() && first.back().direction == s.direction && !first.back().poses.empty()) {
      // One direction across the junction: the shared pose once.
      first.back().poses.insert(first.back().poses.end(), s.poses.begin() + 1, s.poses.end());
    } else {
      first.push_back(s);  // a cusp (or the first piece): the junction pose ends one, starts the next
    }
  }
  return first;
}

}  // namespace sylva::planning::detail
