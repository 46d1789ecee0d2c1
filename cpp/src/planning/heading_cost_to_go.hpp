#pragma once
// Internal: a coarse cost-to-go over (x, y, heading, driving direction) for hybrid A*, the
// heading- and footprint-aware heuristic the 2-D one is not. The 2-D cost-to-go knows
// neither the heading nor the turning radius: from a pose facing away from candidates that
// all face one way, or in a pocket of trunks where the 6.2 m footprint can turn only in
// cusps, the real cost is several times the 2-D one and the search expands every cell and
// heading whose g + h2d is below it. This table is a search from the goal poses towards the
// start over a coarse hybrid lattice (cells of `cell_m`, `headings` bins) that drives the
// machine's own primitives backwards: arcs at the minimum turning radius, each turning
// exactly one heading bin, straight segments of the same length, forward and backward, with
// the lattice's cusp cost; each coarse state keeps the continuous pose it was first reached
// with (as hybrid A* does), so the costs are lengths of real curves, not of rounded moves.
// It is an A* towards the start (cost + straight line to the start), so it settles the
// states between the goals and the start, not the whole map, and gives every state it did
// not settle a lower bound of its cost from the last order popped. A state counts as
// free when the footprint shrunk by `footprint_margin_m` is free at that pose (only the
// pose, not the arc to it), so that the one pose a coarse state keeps, just touching a
// trunk, does not close a passage that the fine lattice's poses beside it take.
//
// It is a guide, not a proven lower bound: a coarse state's cost is that of its own pose,
// another pose in the same cell and heading bin may do better, so the search's first path
// can be dearer than the 2-D search's (docs/planning.md gives the measured cost). Hybrid A*
// therefore orders its open nodes by it but prunes and stops on the 2-D cost-to-go alone,
// so no node that can lead to a cheaper path is dropped for it. To keep it close: at() is the least over the neighbouring states less one primitive (as the 2-D
// cost-to-go takes a cell off), and hybrid A* uses max(2-D, this), so where the coarse
// lattice finds nothing the 2-D cost-to-go is what is left (a coarse state not settled
// gets its lower bound, never +inf: only the 2-D cost-to-go declares a node hopeless).
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "sylva/core/pose.hpp"
#include "sylva/planning/footprint_checker.hpp"

namespace sylva::planning::detail {

struct HeadingCostToGoParams {
  double cell_m = 1.0;   ///< xy cell of the coarse lattice (two cells of hybrid A*'s)
  int headings = 36;     ///< heading bins (10 deg); one arc of length rho * 2 pi / headings turns one bin
  double switch_cost_m = 2.0;   ///< cost of a change of driving direction (hybrid A*'s cusp cost)
  double reverse_factor = 1.0;  ///< cost factor of backward driving (hybrid A*'s)
  /// The footprint is shrunk by this much on every side for the coarse states' checks, so
  /// that a coarse state whose own pose just touches a trunk does not close a way that a
  /// pose of the fine lattice beside it takes (hybrid A* sets half its own cell, 0.25 m).
  double footprint_margin_m = 0.25;
  /// The search goes on past the start until its order (cost + line to the start) exceeds
  /// this times the start's cost plus one step, so that the poses around the start and the
  /// detours the fine search may try are settled too; 1.5 measured on the mission's pocket
  /// problems (1.0 left the start's neighbours unsettled: 1.6 x the expansions at 1.0).
  double beyond_start_factor = 1.5;
  /// The grid covers the box of the start and the goals grown by this (m) on every side,
  /// clipped to the map, not the whole map: on the 286 m airborne real map a whole-map table
  /// is ~200 MB per plan (five arrays of 2 x cells x headings). 50 m covers the planning eval's
  /// 50 m and the mission's 40 m stands whole from any start and goals on them, and is 6
  /// turning radii of way round an obstacle beyond the box elsewhere (where the guide finds
  /// none, the 2-D cost-to-go alone orders the search).
  double grid_margin_m = 50.0;
};

/// The table: the coarse lattice searched backwards from `goals` towards one start, built once per search.
class HeadingCostToGo {
 public:
  /// Builds the table for a search from `start`. Throws InvalidArgument for bad parameters.
  HeadingCostToGo(const FootprintChecker& checker, const FootprintShape& shape, double turning_radius_m,
                  const Pose2& start, const std::vector<Pose2>& goals, const HeadingCostToGoParams& params = {});

  /// Estimated cost-to-go from `p` whose last motion had `direction` (+1 forward, -1
  /// backward, 0 none): the cheaper of the two next directions, a cusp charged when it
  /// turns the direction round, less one primitive; 0 when the table is not usable().
  double at(const Pose2& p, int direction) const;
  /// False when the coarse lattice found no way from the start's state to a goal (the
  /// footprint shrunk as it is still does not pass, or the start is off its grid): then the
  /// table says nothing and at() is 0.
  bool usable() const { return usable_; }
  /// Coarse states settled by the Dijkstra.
  std::size_t settled() const { return settled_; }
  /// States of the grid (cells x heading bins; two slots each, one per driving direction).
  std::size_t gridStates() const { return cost_.size() / 2; }
  /// Length of one primitive (m): rho times one heading bin.
  double stepLength() const { return step_m_; }

 private:
  bool stateOf(const Pose2& p, std::size_t& cell_bin) const;
  /// The states of the 2 x 2 cells whose centres surround a pose and of the two bins whose
  /// centres bracket its heading (fewer at the map's edge), with their cells' centres.
  struct Envelope {
    std::array<std::size_t, 8> state{};
    std::array<Eigen::Vector2d, 8> centre{};
    std::size_t count = 0;
  };
  Envelope envelope(const Pose2& p) const;

  HeadingCostToGoParams params_;
  Eigen::Vector2d origin_;
  int nx_ = 0;
  int ny_ = 0;
  double step_m_ = 0.0;
  Eigen::Vector2d start_ = Eigen::Vector2d::Zero();
  double frontier_m_ = 0.0;  ///< cost + line of the last state settled (an unsettled one's cost + line is at least this)
  bool usable_ = false;
  std::size_t settled_ = 0;
  std::vector<float> cost_;  ///< per (cell, bin) x direction (index * 2 + (dir > 0)); +inf unsettled
};

}  // namespace sylva::planning::detail
