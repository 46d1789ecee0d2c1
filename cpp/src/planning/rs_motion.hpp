#pragma once
// Internal: sampling of Reeds-Shepp motions shared by the motion validator and the dense
// path interpolation, so that every pose of a returned path is one that was checked.
// Not a public header: it speaks OMPL types.
#include <ompl/base/MotionValidator.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/ReedsSheppStateSpace.h>
#include <ompl/base/spaces/SE2StateSpace.h>

#include <cstddef>
#include <memory>
#include <utility>
#include <vector>

#include "sylva/core/pose.hpp"
#include "sylva/planning/base_planner.hpp"

namespace sylva::planning::detail {

/// Writes `p` into an SE(2) state. OMPL's SO(2) is [-pi, pi); a yaw already in that range is
/// kept bitwise (wrapAngle is not idempotent in the last bit), so every planner stage that
/// converts the same Pose2 gets the same state, and the path's states are the checked ones.
inline void setSe2State(const Pose2& p, ompl::base::State* s) {
  auto* st = s->as<ompl::base::SE2StateSpace::StateType>();
  st->setXY(p.x, p.y);
  double yaw = p.yaw_rad;
  if (yaw < -M_PI || yaw >= M_PI) {
    yaw = wrapAngle(yaw);
    if (yaw >= M_PI) yaw -= 2.0 * M_PI;
  }
  st->setYaw(yaw);
}

/// The pose of an SE(2) state.
inline Pose2 se2Pose(const ompl::base::State* s) {
  const auto* st = s->as<ompl::base::SE2StateSpace::StateType>();
  return {st->getX(), st->getY(), st->getYaw()};
}

/// Exposes the protected interpolation along a given Reeds-Shepp path (needed to label
/// every sample with its driving direction and to sample a path computed once).
class RsSpace : public ompl::base::ReedsSheppStateSpace {
 public:
  explicit RsSpace(double rho) : ompl::base::ReedsSheppStateSpace(rho) {}
  using ompl::base::ReedsSheppStateSpace::interpolate;
  double turningRadius() const { return rho_; }
};

/// One sample along a Reeds-Shepp path: fraction t of its length, driving direction of
/// its segment (+1 / -1), and whether it is a pose of the dense path (every `subdivision`-th).
struct RsSample {
  double t = 0.0;
  int direction = 1;
  bool dense = false;
};

/// A piece of a Reeds-Shepp word shorter than this (metres) is no motion. OMPL's word
/// formulas accept a piece of length in [-10 eps, 0) turning radii and round others near
/// zero, so the word of a plain arc (a lattice primitive, forward or backward) can carry a
/// numerically zero piece of the other driving direction. Sampled, such a piece is a
/// zero-length segment of the other direction between two of the same: two cusps the
/// machine would stop and wait at for nothing. A micrometre
/// is far above that rounding and far below the map resolution and the check step.
inline constexpr double kNoMotionPieceLength_m = 1e-6;

/// Samples of `rs` (lengths in turning radii, as OMPL stores them): each piece k at least
/// kNoMotionPieceLength_m long gets n_k = max(1, ceil(|l_k| rho / dense_step_m)) dense
/// steps, each split into `subdivision` check steps; a shorter piece gets none (its length
/// still counts in the fractions of the later pieces) and the last sample is the curve's
/// end (t = 1). A curve with no piece that long has no samples. The dense samples are
/// computed with the same arithmetic as the check samples (index i of subdivision * n_k), so
/// their fractions are bitwise equal and interpolating them gives exactly the checked states.
void sampleReedsShepp(const ompl::base::ReedsSheppStateSpace::ReedsSheppPath& rs, double rho, double dense_step_m,
                      int subdivision, std::vector<RsSample>& out);

/// The driving directions of a Reeds-Shepp curve's moving pieces (those at least
/// kNoMotionPieceLength_m long, the ones sampleReedsShepp samples): the first and last
/// (+1 forward / -1 backward; 0 for a curve without motion) and the cusps between them.
struct RsDirections {
  int first = 0;
  int last = 0;
  int cusps = 0;
};
RsDirections rsDirections(const ompl::base::ReedsSheppStateSpace::ReedsSheppPath& rs, double rho);

/// Cusps of the path along `states` (each consecutive pair joined by its Reeds-Shepp curve):
/// inside the curves and where one curve's last moving piece and the next one's first drive
/// opposite ways; the changes of driving direction the machine stops for.
int pathCusps(const RsSpace& space, const std::vector<const ompl::base::State*>& states);

/// The dense path along `states`, each consecutive pair joined by its Reeds-Shepp curve: the
/// dense samples of sampleReedsShepp (bitwise the states the motion validator checked),
/// split into segments of one driving direction, the cusp pose ending one segment and
/// starting the next; the first segment starts at states.front(). Every segment moves (no
/// sample of a no-motion piece) and consecutive segments differ in direction. Empty when no
/// curve has a sample (every state at the first).
std::vector<PathSegment> denseSegments(const RsSpace& space, const std::vector<ompl::base::State*>& states,
                                       double dense_step_m, int subdivision);

/// Motion validator over Reeds-Shepp motions that checks the end state and every sample of
/// sampleReedsShepp (check step = dense_step_m / subdivision). Used by all planners, the
/// shortcutting and hybrid A*, so the dense interpolation of an accepted path visits only
/// checked poses (OMPL's DiscreteMotionValidator samples uniform fractions of the whole
/// curve: a zero-margin path could then fail the dense re-check between two checked poses).
class RsMotionValidator : public ompl::base::MotionValidator {
 public:
  /// The boolean check visits every kCoarseStride-th sample first (then the others), so a
  /// blocked motion fails after few checks; the check with `last_valid` walks in order.
  static constexpr std::size_t kCoarseStride = 8;

  RsMotionValidator(const ompl::base::SpaceInformationPtr& si, std::shared_ptr<RsSpace> space, double dense_step_m,
                    int subdivision);
  bool checkMotion(const ompl::base::State* s1, const ompl::base::State* s2) const override;
  bool checkMotion(const ompl::base::State* s1, const ompl::base::State* s2,
                   std::pair<ompl::base::State*, double>& last_valid) const override;

 private:
  std::shared_ptr<RsSpace> space_;
  double dense_step_m_;
  int subdivision_;
};

/// Subdivision of the dense step that makes the check step at most `check_step_m`.
int checkSubdivision(double dense_step_m, double check_step_m);

}  // namespace sylva::planning::detail
