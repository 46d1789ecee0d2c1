#include "sylva/control/pure_pursuit.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "sylva/core/error.hpp"

namespace sylva::control {

namespace {
// Larger slip estimates (a machine sliding sideways, pose glitches) do not lengthen the
// look-ahead further.
constexpr double kMaxSlipForLookaheadRad = 0.5;
}  // namespace

std::string trackingStatusName(TrackingStatus s) {
  switch (s) {
    case TrackingStatus::Idle: return "idle";
    case TrackingStatus::Tracking: return "tracking";
    case TrackingStatus::WaitingAtCusp: return "waiting_at_cusp";
    case TrackingStatus::GoalReached: return "goal_reached";
    case TrackingStatus::FailedOffPath: return "failed_off_path";
    case TrackingStatus::FailedNoProgress: return "failed_no_progress";
    case TrackingStatus::FailedGoalMissed: return "failed_goal_missed";
  }
  return "unknown";
}

void PurePursuitConfig::visitFields(FieldVisitor& v) {
  v.field("lookahead_base_m", lookahead_base_m);
  v.field("lookahead_gain_s", lookahead_gain_s);
  v.field("lookahead_min_m", lookahead_min_m);
  v.field("lookahead_max_m", lookahead_max_m);
  v.field("max_speed_forward_mps", max_speed_forward_mps);
  v.field("max_speed_backward_mps", max_speed_backward_mps);
  v.field("min_speed_mps", min_speed_mps);
  v.field("max_accel_mps2", max_accel_mps2);
  v.field("max_lateral_accel_mps2", max_lateral_accel_mps2);
  v.field("max_curvature_radpm", max_curvature_radpm);
  v.field("goal_tolerance_m", goal_tolerance_m);
  v.field("segment_end_tolerance_m", segment_end_tolerance_m);
  v.field("stopped_speed_mps", stopped_speed_mps);
  v.field("cusp_wait_s", cusp_wait_s);
  v.field("max_path_error_m", max_path_error_m);
  v.field("no_progress_timeout_s", no_progress_timeout_s);
  v.field("min_progress_m", min_progress_m);
  v.field("heading_error_gain", heading_error_gain);
  v.field("slip_lookahead_gain_m_per_rad", slip_lookahead_gain_m_per_rad);
  v.field("slip_filter_time_s", slip_filter_time_s);
  v.field("slip_min_speed_mps", slip_min_speed_mps);
}

void PurePursuitConfig::validate() const {
  const std::string n = "PurePursuitConfig.";
  auto positive = [&](double value, const char* field) {
    require(std::isfinite(value) && value > 0.0, n + field + " must be finite and > 0 (got " +
                                                     std::to_string(value) + ")");
  };
  auto non_negative = [&](double value, const char* field) {
    require(std::isfinite(value) && value >= 0.0, n + field + " must be finite and >= 0");
  };
  non_negative(lookahead_base_m, "lookahead_base_m");
  non_negative(lookahead_gain_s, "lookahead_gain_s");
  positive(lookahead_min_m, "lookahead_min_m");
  require(lookahead_max_m >= lookahead_min_m, n + "lookahead_max_m must be >= lookahead_min_m");
  positive(max_speed_forward_mps, "max_speed_forward_mps");
  positive(max_speed_backward_mps, "max_speed_backward_mps");
  positive(min_speed_mps, "min_speed_mps");
  require(min_speed_mps <= std::min(max_speed_forward_mps, max_speed_backward_mps),
          n + "min_speed_mps must be <= both maximum speeds");
  positive(max_accel_mps2, "max_accel_mps2");
  positive(max_lateral_accel_mps2, "max_lateral_accel_mps2");
  non_negative(max_curvature_radpm, "max_curvature_radpm");
  positive(goal_tolerance_m, "goal_tolerance_m");
  positive(segment_end_tolerance_m, "segment_end_tolerance_m");
  positive(stopped_speed_mps, "stopped_speed_mps");
  non_negative(cusp_wait_s, "cusp_wait_s");
  positive(max_path_error_m, "max_path_error_m");
  positive(no_progress_timeout_s, "no_progress_timeout_s");
  positive(min_progress_m, "min_progress_m");
  non_negative(heading_error_gain, "heading_error_gain");
  non_negative(slip_lookahead_gain_m_per_rad, "slip_lookahead_gain_m_per_rad");
  non_negative(slip_filter_time_s, "slip_filter_time_s");
  positive(slip_min_speed_mps, "slip_min_speed_mps");
}

PurePursuit::PurePursuit(const PurePursuitConfig& config) : config_(config) { config_.validate(); }

void PurePursuit::setPath(const TrackingPath& path) {
  path.validate();
  path_ = path;
  segments_.clear();
  for (const auto& in : path.segments) {
    Segment seg;
    seg.direction = in.direction;
    for (const auto& p : in.poses) {
      const Eigen::Vector2d q = p.translation();
      // Duplicate points carry no direction and would give zero-length pieces.
      if (!seg.points.empty() && (q - seg.points.back()).norm() < 1e-6) continue;
      seg.points.push_back(q);
    }
    const double sign = in.direction == DriveDirection::Forward ? 1.0 : -1.0;
    if (seg.points.size() >= 2) {
      const Eigen::Vector2d d = seg.points.back() - seg.points[seg.points.size() - 2];
      seg.end_tangent = d.normalized();
    } else {
      // A one-point segment: the direction of travel comes from its heading.
      const double yaw = in.poses.back().yaw_rad;
      seg.end_tangent = sign * Eigen::Vector2d(std::cos(yaw), std::sin(yaw));
    }
    seg.s.assign(seg.points.size(), 0.0);
    for (std::size_t i = 1; i < seg.points.size(); ++i)
      seg.s[i] = seg.s[i - 1] + (seg.points[i] - seg.points[i - 1]).norm();
    seg.length = seg.s.back();
    // A segment that ends within the segment-end tolerance of the previous one's end and is
    // shorter than it adds no motion the tracker can resolve, whatever its direction: drop
    // it. Kept, one with the other direction is two cusps (stop, wait, reverse, stop, wait)
    // for nothing. A path from a file or another planner can carry such segments (sylva's
    // base planner emits none: a numerically zero Reeds-Shepp piece gets no sample,
    // planning/rs_motion.hpp).
    if (!segments_.empty() && seg.length < config_.segment_end_tolerance_m &&
        (segments_.back().points.back() - seg.points.back()).norm() < config_.segment_end_tolerance_m)
      continue;
    segments_.push_back(std::move(seg));
  }
  reset();
  status_ = TrackingStatus::Tracking;
}

void PurePursuit::reset() {
  current_ = 0;
  s_ = 0.0;
  fresh_segment_ = true;
  last_speed_cmd_ = 0.0;
  have_time_ = false;
  wait_start_s_ = -1.0;
  progress_ref_s_ = 0.0;
  progress_ref_time_s_ = 0.0;
  have_prev_pos_ = false;
  ground_velocity_.setZero();
  status_ = segments_.empty() ? TrackingStatus::Idle : TrackingStatus::Tracking;
  last_ = PurePursuitOutput{};
}

Eigen::Vector2d PurePursuit::pointAt(const Segment& seg, double s) const {
  if (seg.points.size() == 1 || s <= 0.0) {
    if (s <= 0.0 && seg.points.size() > 1) {
      const Eigen::Vector2d t0 = (seg.points[1] - seg.points[0]).normalized();
      return seg.points[0] + s * t0;
    }
    return seg.points.front() + s * seg.end_tangent;
  }
  if (s >= seg.length) return seg.points.back() + (s - seg.length) * seg.end_tangent;  // extend past the end
  const auto it = std::upper_bound(seg.s.begin(), seg.s.end(), s);
  const auto i = static_cast<std::size_t>(std::max<std::ptrdiff_t>(1, it - seg.s.begin()));
  const double piece = seg.s[i] - seg.s[i - 1];
  const double t = piece > 0.0 ? (s - seg.s[i - 1]) / piece : 0.0;
  return seg.points[i - 1] + t * (seg.points[i] - seg.points[i - 1]);
}

double PurePursuit::capCurvature(double kappa) const {
  const double cap = config_.max_curvature_radpm;
  return cap > 0.0 ? std::clamp(kappa, -cap, cap) : kappa;
}

double PurePursuit::project(const Segment& seg, const Eigen::Vector2d& p, double s_lo, double s_hi,
                            double& dist) const {
  if (seg.points.size() == 1) {
    // A single point: the path is the line through it along its heading (lateral distance),
    // progress is the signed distance along that line (<= 0 before the point).
    const Eigen::Vector2d rel = p - seg.points.front();
    const double along = rel.dot(seg.end_tangent);
    dist = (rel - along * seg.end_tangent).norm();
    return std::min(0.0, along);
  }
  double best_s = s_lo;
  double best_d = std::numeric_limits<double>::infinity();
  for (std::size_t i = 1; i < seg.points.size(); ++i) {
    if (seg.s[i] < s_lo || seg.s[i - 1] > s_hi) continue;  // windowed: never jump along the path
    const Eigen::Vector2d a = seg.points[i - 1];
    const Eigen::Vector2d ab = seg.points[i] - a;
    const double l2 = ab.squaredNorm();
    double t = l2 > 0.0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
    double s = seg.s[i - 1] + t * std::sqrt(l2);
    s = std::clamp(s, s_lo, s_hi);
    const Eigen::Vector2d q = pointAt(seg, s);
    const double d = (q - p).norm();
    if (d < best_d) {
      best_d = d;
      best_s = s;
    }
  }
  // Beyond the end: measure against the extension so overshoot is seen as positive progress.
  const double along_end = (p - seg.points.back()).dot(seg.end_tangent);
  if (along_end > 0.0 && best_s >= seg.length - 1e-9) {
    best_s = seg.length + along_end;
    best_d = (p - pointAt(seg, best_s)).norm();
  }
  dist = best_d;
  return best_s;
}

PurePursuitOutput PurePursuit::update(const Pose2& pose, double speed_mps, double time_s) noexcept {
  PurePursuitOutput out;
  out.status = status_;
  if (segments_.empty() || status_ == TrackingStatus::Idle) {
    out.status = TrackingStatus::Idle;
    return out;
  }
  if (status_ == TrackingStatus::GoalReached || trackingFailed(status_)) {
    out = last_;
    out.speed_mps = 0.0;
    out.status = status_;
    return out;
  }
  if (!std::isfinite(pose.x) || !std::isfinite(pose.y) || !std::isfinite(pose.yaw_rad) || !std::isfinite(time_s)) {
    out.status = status_;
    return out;  // zero command on garbage input
  }
  if (!std::isfinite(speed_mps)) speed_mps = 0.0;
  const double dt = have_time_ ? std::clamp(time_s - last_time_s_, 0.0, 1.0) : 0.0;
  if (!have_time_) {
    progress_ref_time_s_ = time_s;
    progress_ref_s_ = 0.0;
  }
  have_time_ = true;
  last_time_s_ = time_s;

  const Eigen::Vector2d p = pose.translation();
  {
    const Segment& goal_seg = segments_.back();
    const Eigen::Vector2d rel = p - goal_seg.points.back();
    const Eigen::Vector2d& t = goal_seg.end_tangent;
    out.goal_along_m = rel.dot(t);
    out.goal_across_m = t.x() * rel.y() - t.y() * rel.x();
    out.goal_distance_m = rel.norm();
  }
  if (have_prev_pos_ && dt > 0.0) {
    const double alpha = dt / (config_.slip_filter_time_s + dt);
    ground_velocity_ += alpha * ((p - prev_pos_) / dt - ground_velocity_);
  }
  if (dt > 0.0 || !have_prev_pos_) prev_pos_ = p;  // a same-time call (chained segment) keeps the sample
  have_prev_pos_ = true;
  const Segment* seg = &segments_[current_];
  const bool last_segment = current_ + 1 == segments_.size();
  const double sign = seg->direction == DriveDirection::Forward ? 1.0 : -1.0;
  // Slip angle: course of the ground velocity minus the direction of travel (see
  // slip_lookahead_gain_m_per_rad); only while moving the way the segment goes.
  const Eigen::Vector2d travel = sign * Eigen::Vector2d(std::cos(pose.yaw_rad), std::sin(pose.yaw_rad));
  double slip = 0.0;
  if (ground_velocity_.norm() >= config_.slip_min_speed_mps && ground_velocity_.dot(travel) > 0.0)
    slip = std::atan2(travel.x() * ground_velocity_.y() - travel.y() * ground_velocity_.x(), travel.dot(ground_velocity_));
  out.slip_angle_rad = slip;
  const double lookahead =
      std::clamp(config_.lookahead_base_m + config_.lookahead_gain_s * std::abs(speed_mps), config_.lookahead_min_m,
                 config_.lookahead_max_m) +
      config_.slip_lookahead_gain_m_per_rad * std::min(std::abs(slip), kMaxSlipForLookaheadRad);
  double dist = 0.0;
  if (fresh_segment_) {
    // Entering a segment: start from wherever the machine projects (may be < 0 before its start).
    s_ = project(*seg, p, -1e9, lookahead + 2.0, dist);
    fresh_segment_ = false;
    progress_ref_s_ = s_;
    progress_ref_time_s_ = time_s;
  }
  s_ = std::max(s_, project(*seg, p, s_ - 0.5, s_ + lookahead + 2.0, dist));
  out.segment_index = static_cast<int>(current_);
  out.path_error_m = dist;
  out.progress_m = std::min(s_, seg->length);
  out.remaining_m = std::max(0.0, seg->length - s_);
  const double to_end = (seg->points.back() - p).norm();
  const double along_end = (p - seg->points.back()).dot(seg->end_tangent);

  // ---- waiting at a cusp (machine time) ----
  if (status_ == TrackingStatus::WaitingAtCusp) {
    out.status = status_;
    out.speed_mps = 0.0;
    out.curvature_radpm = 0.0;
    if (std::abs(speed_mps) < config_.stopped_speed_mps) {
      if (wait_start_s_ < 0.0) wait_start_s_ = time_s;
      if (time_s - wait_start_s_ >= config_.cusp_wait_s) {
        ++current_;
        s_ = 0.0;
        fresh_segment_ = true;
        status_ = TrackingStatus::Tracking;
        wait_start_s_ = -1.0;
        progress_ref_s_ = 0.0;
        progress_ref_time_s_ = time_s;
        last_speed_cmd_ = 0.0;
      }
    }
    // Steer already for the next segment's first look-ahead so the wheels turn while standing.
    if (current_ + 1 < segments_.size() || status_ == TrackingStatus::Tracking) {
      const Segment& next = status_ == TrackingStatus::Tracking ? segments_[current_] : segments_[current_ + 1];
      double d2 = 0.0;
      const double s_next = project(next, p, -0.5, lookahead + 2.0, d2);
      const Eigen::Vector2d la = pointAt(next, s_next + lookahead);
      const Eigen::Vector2d local = pose.rotation().transpose() * (la - p);
      const double l2 = local.squaredNorm();
      if (l2 > 1e-9)
        out.curvature_radpm = capCurvature(2.0 * local.y() / l2);
      out.lookahead_point = la;
    }
    last_ = out;
    return out;
  }

  // ---- segment end reached? ----
  const double end_tol = last_segment ? config_.goal_tolerance_m : config_.segment_end_tolerance_m;
  const bool at_end = s_ >= seg->length - end_tol && (to_end <= end_tol || along_end >= 0.0);
  if (at_end && !last_segment && segments_[current_ + 1].direction == seg->direction) {
    // Same direction: no stop, continue on the next segment.
    ++current_;
    s_ = 0.0;
    fresh_segment_ = true;
    progress_ref_s_ = 0.0;
    progress_ref_time_s_ = time_s;
    return update(pose, speed_mps, time_s);
  }
  const bool stopped = std::abs(speed_mps) < config_.stopped_speed_mps;
  // At the goal the speed is a position control of the along-path distance to it: the
  // braking profile of the segment end (v = sqrt(2 a d / 2)) without the creep floor, signed
  // (back onto the goal at creep speed after an overshoot); below the speed at which the
  // machine counts as stopped the command is zero (the goal's line is reached).
  double goal_speed = 0.0;
  if (at_end && last_segment) {
    goal_speed = std::sqrt(config_.max_accel_mps2 * std::abs(along_end));
    if (goal_speed < config_.stopped_speed_mps) goal_speed = 0.0;
    if (along_end > 0.0) goal_speed = -std::min(goal_speed, config_.min_speed_mps);
    if (stopped && (to_end <= config_.goal_tolerance_m || goal_speed == 0.0)) {
      status_ = to_end <= config_.goal_tolerance_m ? TrackingStatus::GoalReached : TrackingStatus::FailedGoalMissed;
      out.status = status_;
      out.speed_mps = 0.0;
      last_speed_cmd_ = 0.0;
      last_ = out;
      return out;
    }
  } else if (at_end && (stopped || along_end >= 0.0)) {
    if (stopped) {
      status_ = TrackingStatus::WaitingAtCusp;  // the next segment drives the other way
      wait_start_s_ = time_s;
    }
    out.status = status_;
    out.speed_mps = 0.0;
    last_speed_cmd_ = 0.0;
    last_ = out;
    return out;
  }

  // ---- failure signals ----
  if (dist > config_.max_path_error_m) {
    status_ = TrackingStatus::FailedOffPath;
    out.status = status_;
    out.speed_mps = 0.0;
    last_ = out;
    return out;
  }
  if (s_ - progress_ref_s_ >= config_.min_progress_m) {
    progress_ref_s_ = s_;
    progress_ref_time_s_ = time_s;
  } else if (time_s - progress_ref_time_s_ > config_.no_progress_timeout_s) {
    status_ = TrackingStatus::FailedNoProgress;
    out.status = status_;
    out.speed_mps = 0.0;
    last_ = out;
    return out;
  }

  // ---- pure pursuit curvature ----
  const Eigen::Vector2d la = pointAt(*seg, s_ + lookahead);
  out.lookahead_point = la;
  const Eigen::Vector2d local = pose.rotation().transpose() * (la - p);
  const double l2 = local.squaredNorm();
  double kappa = l2 > 1e-9 ? 2.0 * local.y() / l2 : 0.0;
  if (config_.heading_error_gain > 0.0 && seg->points.size() >= 2) {
    const Eigen::Vector2d tangent = (pointAt(*seg, s_ + 0.5) - pointAt(*seg, s_ - 0.5)).normalized() * sign;
    const double path_yaw = std::atan2(tangent.y(), tangent.x());
    const double machine_yaw = sign > 0.0 ? pose.yaw_rad : wrapAngle(pose.yaw_rad + M_PI);
    kappa += config_.heading_error_gain * wrapAngle(path_yaw - machine_yaw) * sign;
  }
  kappa = capCurvature(kappa);
  out.curvature_radpm = kappa;

  // ---- speed profile: maximum, curve limit, stop at the segment end, acceleration ramp ----
  const double vmax = sign > 0.0 ? config_.max_speed_forward_mps : config_.max_speed_backward_mps;
  double v = vmax;
  if (std::abs(kappa) > 1e-9) v = std::min(v, std::sqrt(config_.max_lateral_accel_mps2 / std::abs(kappa)));
  const double remaining = std::max(0.0, seg->length - s_);
  v = std::min(v, std::max(config_.min_speed_mps, std::sqrt(2.0 * config_.max_accel_mps2 * 0.5 * remaining)));
  if (at_end && last_segment)
    v = std::clamp(goal_speed, -v, v);  // < 0: back onto the goal against the segment's direction
  else if (along_end >= 0.0)
    v = 0.0;
  // The ramp on the last command in this segment's direction of travel: a reversal onto the
  // goal changes the command's sign at the ramp's rate, not in one cycle.
  const double prev = sign * last_speed_cmd_;
  if (dt > 0.0) {
    v = std::min(v, prev + config_.max_accel_mps2 * dt);
    if (v < 0.0) v = std::max(v, prev - config_.max_accel_mps2 * dt);
  }
  out.speed_mps = sign * v;
  last_speed_cmd_ = out.speed_mps;
  out.status = TrackingStatus::Tracking;
  last_ = out;
  return out;
}

}  // namespace sylva::control
