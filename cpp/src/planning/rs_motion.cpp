#include "rs_motion.hpp"

#include "check_order.hpp"

#include <algorithm>
#include <cmath>

namespace ob = ompl::base;

namespace sylva::planning::detail {

void sampleReedsShepp(const ob::ReedsSheppStateSpace::ReedsSheppPath& rs, double rho, double dense_step_m,
                      int subdivision, std::vector<RsSample>& out) {
  out.clear();
  const double total = rs.length();
  if (!(total > 0.0)) return;
  double done = 0.0;
  for (int k = 0; k < 5; ++k) {
    const double lk = rs.length_[k];
    if (std::abs(lk) * rho < kNoMotionPieceLength_m) {
      done += std::abs(lk);
      continue;
    }
    const int dir = lk > 0.0 ? 1 : -1;
    const int n = std::max(1, static_cast<int>(std::ceil(std::abs(lk) * rho / dense_step_m)));
    const int steps = n * subdivision;
    for (int i = 1; i <= steps; ++i) {
      const double t = std::min(1.0, (done + std::abs(lk) * static_cast<double>(i) / static_cast<double>(steps)) / total);
      out.push_back({t, dir, i % subdivision == 0});
    }
    done += std::abs(lk);
  }
  // The end state, also when a no-motion piece follows the last sampled one.
  if (!out.empty()) out.back().t = 1.0;
}

RsDirections rsDirections(const ob::ReedsSheppStateSpace::ReedsSheppPath& rs, double rho) {
  RsDirections d;
  for (int k = 0; k < 5; ++k) {
    const double lk = rs.length_[k];
    if (std::abs(lk) * rho < kNoMotionPieceLength_m) continue;
    const int dir = lk > 0.0 ? 1 : -1;
    if (d.first == 0) d.first = dir;
    else if (dir != d.last) ++d.cusps;
    d.last = dir;
  }
  return d;
}

int pathCusps(const RsSpace& space, const std::vector<const ob::State*>& states) {
  int cusps = 0;
  int last = 0;
  for (std::size_t i = 0; i + 1 < states.size(); ++i) {
    const RsDirections d = rsDirections(space.reedsShepp(states[i], states[i + 1]), space.turningRadius());
    if (d.first == 0) continue;
    cusps += d.cusps + (last != 0 && d.first != last ? 1 : 0);
    last = d.last;
  }
  return cusps;
}

std::vector<PathSegment> denseSegments(const RsSpace& space, const std::vector<ob::State*>& states, double dense_step_m,
                                       int subdivision) {
  std::vector<PathSegment> segments;
  if (states.empty()) return segments;
  ob::State* tmp = space.allocState();
  std::vector<RsSample> samples;
  for (std::size_t i = 0; i + 1 < states.size(); ++i) {
    const ob::ReedsSheppStateSpace::ReedsSheppPath rs = space.reedsShepp(states[i], states[i + 1]);
    sampleReedsShepp(rs, space.turningRadius(), dense_step_m, subdivision, samples);
    for (const RsSample& smp : samples) {
      if (!smp.dense) continue;
      if (segments.empty() || segments.back().direction != smp.direction) {
        PathSegment seg;
        seg.direction = smp.direction;
        seg.poses.push_back(segments.empty() ? se2Pose(states.front()) : segments.back().poses.back());
        segments.push_back(std::move(seg));
      }
      space.interpolate(states[i], rs, smp.t, tmp);
      segments.back().poses.push_back(se2Pose(tmp));
    }
  }
  space.freeState(tmp);
  return segments;
}

int checkSubdivision(double dense_step_m, double check_step_m) {
  if (!(check_step_m > 0.0) || check_step_m >= dense_step_m) return 1;
  return static_cast<int>(std::ceil(dense_step_m / check_step_m - 1e-9));
}

RsMotionValidator::RsMotionValidator(const ob::SpaceInformationPtr& si, std::shared_ptr<RsSpace> space,
                                     double dense_step_m, int subdivision)
    : ob::MotionValidator(si), space_(std::move(space)), dense_step_m_(dense_step_m), subdivision_(std::max(1, subdivision)) {}

bool RsMotionValidator::checkMotion(const ob::State* s1, const ob::State* s2) const {
  // The end state first: most rejected motions end in an obstacle.
  if (!si_->isValid(s2)) {
    ++invalid_;
    return false;
  }
  const auto rs = space_->reedsShepp(s1, s2);
  thread_local std::vector<RsSample> samples;
  sampleReedsShepp(rs, space_->turningRadius(), dense_step_m_, subdivision_, samples);
  // The same samples as the in-order check, coarse to fine (check_order.hpp): a blocked
  // curve fails after a few checks (hybrid A*'s failed analytic shots were ~45 % of its
  // time, walking each curve up to its first collision). Same verdict.
  ob::State* tmp = si_->allocState();
  const bool ok = allOfCoarseToFine(samples.size(), kCoarseStride, [&](std::size_t i) {
    space_->interpolate(s1, rs, samples[i].t, tmp);
    return si_->isValid(tmp);
  });
  si_->freeState(tmp);
  if (ok) ++valid_;
  else ++invalid_;
  return ok;
}

bool RsMotionValidator::checkMotion(const ob::State* s1, const ob::State* s2,
                                    std::pair<ob::State*, double>& last_valid) const {
  // The end state first: most rejected motions end in an obstacle.
  if (!si_->isValid(s2)) {
    ++invalid_;
    last_valid.second = 0.0;
    if (last_valid.first != nullptr) si_->copyState(last_valid.first, s1);
    return false;
  }
  const auto rs = space_->reedsShepp(s1, s2);
  // Reused per thread: this runs for every motion RRT* or the shortcutting tries.
  thread_local std::vector<RsSample> samples;
  sampleReedsShepp(rs, space_->turningRadius(), dense_step_m_, subdivision_, samples);
  ob::State* tmp = si_->allocState();
  double last_t = 0.0;
  bool ok = true;
  for (const RsSample& s : samples) {
    space_->interpolate(s1, rs, s.t, tmp);
    if (!si_->isValid(tmp)) {
      ok = false;
      break;
    }
    last_t = s.t;
  }
  if (!ok) {
    last_valid.second = last_t;
    if (last_valid.first != nullptr) {
      if (last_t > 0.0) space_->interpolate(s1, rs, last_t, last_valid.first);
      else si_->copyState(last_valid.first, s1);
    }
  }
  si_->freeState(tmp);
  if (ok) ++valid_;
  else ++invalid_;
  return ok;
}

}  // namespace sylva::planning::detail
