#include "heading_cost_to_go.hpp"
#include "lattice_arc.hpp"

#include "sylva/core/error.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <optional>
#include <queue>
#include <utility>

namespace sylva::planning::detail {

namespace {

// The convex polygon with every edge moved inwards by `margin` (each vertex where the two
// moved edges of its corner meet); nullopt when the polygon is not convex or the margin
// leaves nothing of it.
std::optional<Polygon2> shrinkConvex(const Polygon2& polygon, double margin) {
  const std::vector<Eigen::Vector2d>& v = polygon.vertices();
  const std::size_t n = v.size();
  if (n < 3) return std::nullopt;
  const double orientation = polygon.signedArea() > 0.0 ? 1.0 : -1.0;
  auto edge = [&](std::size_t i) { return Eigen::Vector2d(v[(i + 1) % n] - v[i]); };
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d a = edge(i), b = edge((i + 1) % n);
    if (orientation * (a.x() * b.y() - a.y() * b.x()) < 0.0) return std::nullopt;  // a reflex corner
  }
  // Edge i as the line n_i . p = c_i with n_i its inward unit normal, moved by `margin`.
  std::vector<Eigen::Vector2d> normal(n);
  std::vector<double> offset(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d e = edge(i).normalized();
    normal[i] = orientation * Eigen::Vector2d(-e.y(), e.x());
    offset[i] = normal[i].dot(v[i]) + margin;
  }
  std::vector<Eigen::Vector2d> out;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = (i + n - 1) % n;  // the edges j and i meet at vertex i
    const double det = normal[j].x() * normal[i].y() - normal[j].y() * normal[i].x();
    if (std::abs(det) < 1e-12) continue;  // collinear edges: the vertex is on the moved line already
    out.emplace_back((offset[j] * normal[i].y() - offset[i] * normal[j].y()) / det,
                     (normal[j].x() * offset[i] - normal[i].x() * offset[j]) / det);
  }
  if (out.size() < 3) return std::nullopt;
  Polygon2 shrunk(out);
  // Too large a margin turns the polygon inside out: its orientation flips or it vanishes.
  if (orientation * shrunk.signedArea() <= 1e-9) return std::nullopt;
  for (const Eigen::Vector2d& p : out)
    if (!polygon.contains(p)) return std::nullopt;
  return shrunk;
}

}  // namespace

HeadingCostToGo::HeadingCostToGo(const FootprintChecker& checker, const FootprintShape& shape, double turning_radius_m,
                                 const Pose2& start, const std::vector<Pose2>& goals,
                                 const HeadingCostToGoParams& params)
    : params_(params), origin_(checker.minCorner()) {
  require(std::isfinite(params.cell_m) && params.cell_m > 0.0, "HeadingCostToGoParams.cell_m must be > 0");
  require(params.headings >= 4, "HeadingCostToGoParams.headings must be >= 4");
  require(std::isfinite(turning_radius_m) && turning_radius_m > 0.0, "HeadingCostToGo: turning radius must be > 0");
  require(params.footprint_margin_m >= 0.0 && params.beyond_start_factor >= 1.0 && params.switch_cost_m >= 0.0 &&
              params.reverse_factor > 0.0,
          "HeadingCostToGoParams: margin, switch cost >= 0, reverse factor > 0, beyond_start_factor >= 1");
  require(std::isfinite(params.grid_margin_m) && params.grid_margin_m >= 0.0,
          "HeadingCostToGoParams.grid_margin_m must be finite and >= 0");
  const double bin = 2.0 * M_PI / params.headings;
  step_m_ = turning_radius_m * bin;
  const std::optional<Polygon2> shrunk = shrinkConvex(shape.polygon, params.footprint_margin_m);
  if (!shrunk || goals.empty()) return;  // not usable: at() is 0
  const FootprintShape coarse_shape(*shrunk);
  // The grid: the box of the start and the goals grown by grid_margin_m, on the map's own
  // cells (its corner and cell_m), clipped to the map.
  Eigen::Vector2d lo(start.x, start.y), hi = lo;
  for (const Pose2& g : goals) {
    lo = lo.cwiseMin(Eigen::Vector2d(g.x, g.y));
    hi = hi.cwiseMax(Eigen::Vector2d(g.x, g.y));
  }
  const Eigen::Vector2d extent = checker.maxCorner() - checker.minCorner();
  const auto cells = [&](double length) { return static_cast<int>(std::ceil(length / params.cell_m)); };
  const int map_nx = std::max(1, cells(extent.x())), map_ny = std::max(1, cells(extent.y()));
  auto first = [&](double v, double corner, int n) {
    return std::clamp(static_cast<int>(std::floor((v - params.grid_margin_m - corner) / params.cell_m)), 0, n);
  };
  auto last = [&](double v, double corner, int n) {
    return std::clamp(static_cast<int>(std::ceil((v + params.grid_margin_m - corner) / params.cell_m)), 0, n);
  };
  const int ix0 = first(lo.x(), checker.minCorner().x(), map_nx), iy0 = first(lo.y(), checker.minCorner().y(), map_ny);
  nx_ = last(hi.x(), checker.minCorner().x(), map_nx) - ix0;
  ny_ = last(hi.y(), checker.minCorner().y(), map_ny) - iy0;
  if (nx_ <= 0 || ny_ <= 0) return;  // the start and the goals are off the map
  origin_ = checker.minCorner() + params.cell_m * Eigen::Vector2d(ix0, iy0);
  const std::size_t states = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_) *
                             static_cast<std::size_t>(params.headings);
  cost_.assign(2 * states, std::numeric_limits<float>::infinity());
  std::vector<float> tentative(2 * states, std::numeric_limits<float>::infinity());
  std::vector<Pose2> pose(2 * states);
  // The start counts as reached once a state of its envelope (the states at() reads for it)
  // is settled: the first pose to reach a state is the one it keeps, and the start's own
  // state may be entered only by poses that cannot go on into the pocket the start is in.
  const Envelope around_start = envelope(start);
  if (around_start.count == 0) return;
  std::vector<std::uint8_t> near_start(states, 0);
  for (std::size_t i = 0; i < around_start.count; ++i) near_start[around_start.state[i]] = 1;

  // A* backwards, from the goals towards the start: ordered by cost + straight line to the
  // start (a lower bound of the rest of any curve there), so a settled state's cost is exact
  // and only the states between the goals and the start are settled, not the whole map. A
  // state not settled when the search stops has cost + line >= the last order popped, so
  // its cost is at least that order less its line (at() reads it so).
  start_ = Eigen::Vector2d(start.x, start.y);
  auto line = [&](const Pose2& q) { return std::hypot(q.x - start.x, q.y - start.y); };
  using Item = std::pair<float, std::size_t>;  // (cost + line, slot = state * 2 + (direction > 0))
  std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
  for (const Pose2& g : goals) {
    std::size_t s = 0;
    if (!stateOf(g, s)) continue;
    for (std::size_t d = 0; d < 2; ++d) {
      if (tentative[2 * s + d] > 0.0f) {
        tentative[2 * s + d] = 0.0f;
        pose[2 * s + d] = g;
        open.emplace(static_cast<float>(line(g)), 2 * s + d);
      }
    }
  }
  std::vector<std::uint8_t> is_goal(2 * states, 0);
  for (std::size_t i = 0; i < tentative.size(); ++i) is_goal[i] = tentative[i] == 0.0f ? 1 : 0;
  const double kappa = 1.0 / turning_radius_m;
  double stop_at = std::numeric_limits<double>::infinity();
  while (!open.empty()) {
    const auto [f, slot] = open.top();
    open.pop();
    if (std::isfinite(cost_[slot])) continue;
    const double c = static_cast<double>(tentative[slot]);
    if (static_cast<double>(f) > c + line(pose[slot]) + 1e-3) continue;  // a stale entry
    if (static_cast<double>(f) > stop_at) break;
    cost_[slot] = tentative[slot];
    frontier_m_ = static_cast<double>(f);
    ++settled_;
    if (near_start[slot / 2] && !std::isfinite(stop_at)) {
      usable_ = true;
      stop_at = params.beyond_start_factor * c + step_m_;
    }
    const int dir_here = slot % 2 == 1 ? 1 : -1;  // the first motion from this pose towards the goal
    const Pose2 p = pose[slot];
    // Predecessors: the poses from which a primitive of direction d and turn t ends here,
    // i.e. this pose driven the same arc the other way.
    for (int d = 1; d >= -1; d -= 2) {
      const double len = step_m_ * (d < 0 ? params.reverse_factor : 1.0);
      const double cusp = (!is_goal[slot] && d != dir_here) ? params.switch_cost_m : 0.0;
      for (int t = -1; t <= 1; ++t) {
        const Pose2 q = alongArc(p, -d * step_m_, t * kappa);
        std::size_t s = 0;
        if (!stateOf(q, s)) continue;
        const std::size_t qs = 2 * s + (d > 0 ? 1 : 0);
        const auto nc = static_cast<float>(c + len + cusp);
        if (std::isfinite(cost_[qs]) || nc >= tentative[qs]) continue;
        if (!checker.isFree(coarse_shape, q)) continue;
        tentative[qs] = nc;
        pose[qs] = q;
        open.emplace(static_cast<float>(static_cast<double>(nc) + line(q)), qs);
      }
    }
  }
}

bool HeadingCostToGo::stateOf(const Pose2& p, std::size_t& state) const {
  const int ix = static_cast<int>(std::floor((p.x - origin_.x()) / params_.cell_m));
  const int iy = static_cast<int>(std::floor((p.y - origin_.y()) / params_.cell_m));
  if (ix < 0 || iy < 0 || ix >= nx_ || iy >= ny_) return false;
  const double bin = 2.0 * M_PI / params_.headings;
  auto ih = static_cast<int>(std::lround((wrapAngle(p.yaw_rad) + M_PI) / bin)) % params_.headings;
  state = (static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(ix)) *
              static_cast<std::size_t>(params_.headings) +
          static_cast<std::size_t>(ih);
  return true;
}

HeadingCostToGo::Envelope HeadingCostToGo::envelope(const Pose2& p) const {
  Envelope e;
  const double bin = 2.0 * M_PI / params_.headings;
  const int x0 = static_cast<int>(std::floor((p.x - origin_.x()) / params_.cell_m - 0.5));
  const int y0 = static_cast<int>(std::floor((p.y - origin_.y()) / params_.cell_m - 0.5));
  const int h0 = static_cast<int>(std::floor((wrapAngle(p.yaw_rad) + M_PI) / bin));
  for (int iy = std::max(0, y0); iy <= std::min(ny_ - 1, y0 + 1); ++iy) {
    for (int ix = std::max(0, x0); ix <= std::min(nx_ - 1, x0 + 1); ++ix) {
      for (int ih = h0; ih <= h0 + 1; ++ih) {
        e.state[e.count] = (static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(ix)) *
                               static_cast<std::size_t>(params_.headings) +
                           static_cast<std::size_t>((ih % params_.headings + params_.headings) % params_.headings);
        e.centre[e.count] = origin_ + params_.cell_m * Eigen::Vector2d(ix + 0.5, iy + 0.5);
        ++e.count;
      }
    }
  }
  return e;
}

double HeadingCostToGo::at(const Pose2& p, int direction) const {
  if (!usable_) return 0.0;
  // The least over the envelope: each coarse cost is that of one pose of its state, and the
  // nearest state alone over-estimated where p lies off that pose (measured on pocket
  // problems of the mission: paths up to 16 % dearer than the 2-D search's).
  const Envelope e = envelope(p);
  const double half_diagonal = params_.cell_m * M_SQRT1_2;
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < e.count; ++i) {
    // Not settled: at least the last order popped less the line from the cell to the start.
    const double unsettled = std::max(0.0, frontier_m_ - (e.centre[i] - start_).norm() - half_diagonal);
    auto slot = [&](std::size_t d) {
      const float c = cost_[2 * e.state[i] + d];
      return std::isfinite(c) ? static_cast<double>(c) : unsettled;
    };
    // The next motion against the last one's direction is a cusp.
    best = std::min({best, slot(1) + (direction < 0 ? params_.switch_cost_m : 0.0),
                     slot(0) + (direction > 0 ? params_.switch_cost_m : 0.0)});
  }
  return std::isfinite(best) ? std::max(0.0, best - step_m_) : 0.0;
}

}  // namespace sylva::planning::detail
