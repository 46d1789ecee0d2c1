#include "sylva/planning/drive_body_check.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <limits>
#include <utility>

#include "sylva/core/error.hpp"
#include "sylva/planning/approach_swings.hpp"

namespace sylva::planning {

namespace {

// restingPoses with the contacts given (HeapKinematics::neutralContactsXy computes them with
// trigonometry at every call; the drive's check keeps them).
std::vector<Pose3> restingPosesOn(const std::array<Eigen::Vector2d, machine::kLegCount>& contacts,
                                  const machine::HeapKinematics& kinematics, const mapping::GridMap& map,
                                  const std::string& layer, const Pose2& pose) {
  std::array<Eigen::Vector3d, machine::kLegCount> cs;  // contacts in the heading frame with the ground's height
  std::size_t known = 0;
  for (const Eigen::Vector2d& xy : contacts) {
    const Eigen::Vector2d w = pose.transform(xy);
    if (!map.isInside(w)) break;
    const float h = map.atPosition(layer, w);
    if (!std::isfinite(h)) break;
    cs[known++] = Eigen::Vector3d(xy.x(), xy.y(), static_cast<double>(h));
  }
  if (known < cs.size()) return {groundPose(kinematics, map, layer, pose)};
  const auto& c = cs;
  std::vector<Pose3> out;
  for (std::size_t off = 0; off < c.size(); ++off) {
    // z = a + b x + c y through the three others; the chassis rests there when the fourth
    // wheel's ground is not above the plane.
    std::array<const Eigen::Vector3d*, 3> q{};
    int r = 0;
    for (std::size_t i = 0; i < c.size(); ++i)
      if (i != off) q[static_cast<std::size_t>(r++)] = &c[i];
    // The plane's normal n = (p1 - p0) x (p2 - p0): z = a + b x + c y with b = -n_x / n_z, c = -n_y / n_z.
    const Eigen::Vector3d n = (*q[1] - *q[0]).cross(*q[2] - *q[0]);
    if (std::abs(n.z()) < 1e-9) continue;  // three contacts in a vertical plane (never on a chassis)
    const Eigen::Vector3d plane(q[0]->z() + (n.x() * q[0]->x() + n.y() * q[0]->y()) / n.z(), -n.x() / n.z(),
                                -n.y() / n.z());
    if (c[off].z() > plane(0) + plane(1) * c[off].x() + plane(2) * c[off].y() + 1e-9) continue;
    out.push_back(Pose3::fromRpy({pose.x, pose.y, plane(0)}, std::atan(plane(2)), -std::atan(plane(1)), pose.yaw_rad));
  }
  if (out.empty()) out.push_back(groundPose(kinematics, map, layer, pose));
  return out;
}

}  // namespace

std::vector<Pose3> restingPoses(const machine::HeapKinematics& kinematics, const mapping::GridMap& map,
                                const std::string& layer, const Pose2& pose) {
  require(map.has(layer), "restingPoses: the map has no layer '" + layer + "'");
  require(std::isfinite(pose.x) && std::isfinite(pose.y) && std::isfinite(pose.yaw_rad),
          "restingPoses: the pose must be finite");
  return restingPosesOn(kinematics.neutralContactsXy(), kinematics, map, layer, pose);
}

void DriveBodyConfig::validate() const {
  require(std::isfinite(clearance_m) && clearance_m >= 0.0, "DriveBodyConfig.clearance_m must be finite and >= 0");
}

namespace {

double cross2(const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x();
}

// Counter-clockwise convex hull (Andrew's monotone chain) of the box's 8 corners: its count of
// points in `h`.
std::size_t convexHull(std::array<Eigen::Vector2d, 8> p, std::array<Eigen::Vector2d, 16>& h) {
  std::sort(p.begin(), p.end(), [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  std::size_t k = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cross2(h[k - 2], h[k - 1], p[i]) <= 0.0) --k;
    h[k++] = p[i];
  }
  for (std::size_t i = p.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross2(h[k - 2], h[k - 1], p[i - 1]) <= 0.0) --k;
    h[k++] = p[i - 1];
  }
  return k > 1 ? k - 1 : k;
}

double segmentDistance(const Eigen::Vector2d& q, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((q - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - q).norm();
}

// Signed distance from q to a counter-clockwise convex polygon: negative inside.
double hullDistance(const Eigen::Vector2d& q, const std::array<Eigen::Vector2d, 16>& hull, std::size_t n) {
  double edge = std::numeric_limits<double>::infinity();
  bool inside = n >= 3;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d& a = hull[i];
    const Eigen::Vector2d& b = hull[(i + 1) % n];
    edge = std::min(edge, segmentDistance(q, a, b));
    if (cross2(a, b, q) < 0.0) inside = false;
  }
  return inside ? -edge : edge;
}

}  // namespace

namespace {

// Sliding minimum and maximum over 2 w + 1 samples of a strided line, NaN skipped (NaN out
// where the window holds none): a monotone deque per line, O(n) whatever w.
void slidingRange(const float* in_lo, const float* in_hi, float* out_lo, float* out_hi, int n, int stride, int w) {
  std::deque<int> lo, hi;
  int next = 0;
  for (int i = 0; i < n; ++i) {
    for (; next < n && next <= i + w; ++next) {
      const float vlo = in_lo[next * stride], vhi = in_hi[next * stride];
      if (std::isfinite(vlo)) {
        while (!lo.empty() && in_lo[lo.back() * stride] >= vlo) lo.pop_back();
        lo.push_back(next);
      }
      if (std::isfinite(vhi)) {
        while (!hi.empty() && in_hi[hi.back() * stride] <= vhi) hi.pop_back();
        hi.push_back(next);
      }
    }
    while (!lo.empty() && lo.front() < i - w) lo.pop_front();
    while (!hi.empty() && hi.front() < i - w) hi.pop_front();
    out_lo[i * stride] = lo.empty() ? std::numeric_limits<float>::quiet_NaN() : in_lo[lo.front() * stride];
    out_hi[i * stride] = hi.empty() ? std::numeric_limits<float>::quiet_NaN() : in_hi[hi.front() * stride];
  }
}

// The largest slope |(b, c)| of z = a + b x + c y through the contacts `xy` (any three, and all
// of them in least squares, as restingPoses and groundPose fit them) when their heights lie in
// [0, 1]: the slope is convex in the heights, so its largest is at a corner of that cube.
double slopePerMetreOfRange(const std::array<Eigen::Vector2d, machine::kLegCount>& xy) {
  double best = 0.0;
  const auto fit = [&best](const std::vector<Eigen::Vector2d>& pts) {
    const std::size_t n = pts.size();
    Eigen::MatrixXd P(static_cast<Eigen::Index>(n), 3);
    for (std::size_t i = 0; i < n; ++i) P.row(static_cast<Eigen::Index>(i)) << 1.0, pts[i].x(), pts[i].y();
    const Eigen::MatrixXd normal = P.transpose() * P;
    if (std::abs(normal.determinant()) < 1e-12) return;
    const Eigen::MatrixXd solve = normal.ldlt().solve(P.transpose());
    for (unsigned corner = 0; corner < (1u << n); ++corner) {
      Eigen::VectorXd h(static_cast<Eigen::Index>(n));
      for (std::size_t i = 0; i < n; ++i) h(static_cast<Eigen::Index>(i)) = (corner >> i) & 1u ? 1.0 : 0.0;
      const Eigen::Vector3d plane = solve * h;
      best = std::max(best, std::hypot(plane(1), plane(2)));
    }
  };
  std::vector<Eigen::Vector2d> all(xy.begin(), xy.end());
  fit(all);
  for (std::size_t off = 0; off < all.size(); ++off) {
    std::vector<Eigen::Vector2d> three;
    for (std::size_t i = 0; i < all.size(); ++i)
      if (i != off) three.push_back(all[i]);
    fit(three);
  }
  return best;
}

}  // namespace

DriveBodyCheck::DriveBodyCheck(std::vector<Trunk> trunks, const machine::HeapKinematics& kinematics,
                               const mapping::GridMap& map, const std::string& elevation_layer,
                               const DriveBodyConfig& config)
    : trunks_(std::move(trunks)), kinematics_(kinematics), layer_(elevation_layer), config_(config) {
  config_.validate();
  for (std::size_t i = 0; i < trunks_.size(); ++i)
    require(trunks_[i].position.allFinite() && std::isfinite(trunks_[i].radius_m) && trunks_[i].radius_m >= 0.0,
            "DriveBodyCheck: trunk " + std::to_string(i) + " must have a finite position and radius >= 0");
  const machine::HeapKinematicsConfig& k = kinematics_.config();
  contacts_ = kinematics_.neutralContactsXy();
  if (map.has(layer_)) {
    // A wheel stands on the median of the ground under its tyre, not on one cell: a map's
    // elevation holds single cells of what stands on the ground (a stone, a stem's edge,
    // brush), 0.2 m and more above it in 1 % of the cells of a simulated stand, and one such
    // cell under one wheel would tilt a plane through three. The median over the tyre's
    // diameter square (every 0.2 m), once for the map.
    elevation_ = map.emptyLike();
    const mapping::Layer& in = map.get(layer_);
    mapping::Layer& out = elevation_.add(layer_, std::numeric_limits<float>::quiet_NaN());
    const double res = map.resolution();
    const int step = std::max(1, static_cast<int>(std::lround(0.2 / res)));
    const int half = std::max(0, static_cast<int>(std::floor(k.wheel_radius_m / (step * res))));
    std::vector<float> patch;
    for (int iy = 0; iy < map.cellsY(); ++iy)
      for (int ix = 0; ix < map.cellsX(); ++ix) {
        patch.clear();
        for (int j = -half; j <= half; ++j)
          for (int i = -half; i <= half; ++i) {
            const int x = ix + i * step, y = iy + j * step;
            if (x < 0 || y < 0 || x >= map.cellsX() || y >= map.cellsY()) continue;
            const float h = in(y, x);
            if (std::isfinite(h)) patch.push_back(h);
          }
        const std::size_t samples = static_cast<std::size_t>((2 * half + 1) * (2 * half + 1));
        if (2 * patch.size() <= samples) continue;  // most of the tyre's ground unknown
        std::nth_element(patch.begin(), patch.begin() + static_cast<std::ptrdiff_t>(patch.size() / 2), patch.end());
        out(iy, ix) = patch[patch.size() / 2];
      }
    has_elevation_ = true;
  }
  if (has_elevation_) {
    // The tilt bound's ground range: every contact of restingPoses / groundPose lies within
    // the contacts' largest distance from the base origin, whatever the heading; the nearest
    // cell of a point within that distance lies within one more cell (a square holds the disc).
    double contact_reach = 0.0;
    for (const Eigen::Vector2d& c : kinematics_.neutralContactsXy()) contact_reach = std::max(contact_reach, c.norm());
    slope_per_m_ = slopePerMetreOfRange(kinematics_.neutralContactsXy());
    const int w = static_cast<int>(std::ceil(contact_reach / elevation_.resolution())) + 1;
    const int cx = elevation_.cellsX(), cy = elevation_.cellsY();
    const float* e = elevation_.get(layer_).data();
    std::vector<float> lo(static_cast<std::size_t>(cx) * static_cast<std::size_t>(cy));
    std::vector<float> hi(lo.size()), lo2(lo.size()), hi2(lo.size());
    for (int iy = 0; iy < cy; ++iy) {
      const std::size_t r = static_cast<std::size_t>(iy) * static_cast<std::size_t>(cx);
      slidingRange(e + r, e + r, lo.data() + r, hi.data() + r, cx, 1, w);
    }
    for (int ix = 0; ix < cx; ++ix) slidingRange(lo.data() + ix, hi.data() + ix, lo2.data() + ix, hi2.data() + ix, cy, cx, w);
    range_.resize(lo.size());
    for (std::size_t i = 0; i < lo.size(); ++i) range_[i] = hi2[i] - lo2[i];  // NaN where none is known
  }
  // The cabin facing forward (cabin frame = base frame) and the arm in its x-z plane at the
  // kinematics' retract pose, as GrabManoeuvreChecker::checkSwing places them; the links and
  // the open jaws as HeapKinematics::armOutline has them.
  for (double sx : {-0.5, 0.5})
    for (double sy : {-0.5, 0.5})
      for (double z : {k.cabin_body_bottom_z_m, k.cabin_body_bottom_z_m + k.cabin_body_height_m})
        box_.emplace_back(k.cabin_body_x_m + sx * k.cabin_body_length_m, sy * k.cabin_body_width_m, z);
  const machine::ArmJoints arm = kinematics_.retractPose();
  const Eigen::Vector3d pivot(k.boom_pivot_x_m, 0.0, k.boom_pivot_z_m);
  const double a12 = arm.boom_rad + arm.dipper_rad;
  const Eigen::Vector3d along(std::cos(a12), 0.0, std::sin(a12));
  const Eigen::Vector3d elbow = pivot + k.boom_length_m * Eigen::Vector3d(std::cos(arm.boom_rad), 0.0, std::sin(arm.boom_rad));
  const Eigen::Vector3d dipper_end = elbow + k.dipper_length_m * along;
  const Eigen::Vector3d tip = elbow + (k.dipper_length_m + arm.telescope_m) * along;
  const Eigen::Vector3d gripper = tip - Eigen::Vector3d(0.0, 0.0, k.gripper_drop_m);
  const auto part = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius) {
    Part p;
    p.a = a;
    p.b = b;
    p.radius_m = radius;
    p.z_max = std::max(std::abs(a.z()), std::abs(b.z()));
    p.x_max = std::max(std::abs(a.x()), std::abs(b.x()));
    p.y_max = std::max(std::abs(a.y()), std::abs(b.y()));
    return p;
  };
  // The gripper's sphere at the tip and the rotator down to the gripper point as one capsule;
  // the open jaws a disc about the gripper point (a sphere: a tilted disc's shadow is no wider).
  links_ = {part(pivot, elbow, k.boom_radius_m), part(elbow, dipper_end, k.dipper_radius_m),
            part(elbow, tip, k.telescope_radius_m), part(tip, gripper, k.gripper_radius_m),
            part(gripper, gripper, 0.5 * k.gripper_jaw_span_m)};
  box_part_.a = Eigen::Vector3d(k.cabin_body_x_m - 0.5 * k.cabin_body_length_m, -0.5 * k.cabin_body_width_m, 0.0);
  box_part_.b = Eigen::Vector3d(k.cabin_body_x_m + 0.5 * k.cabin_body_length_m, 0.5 * k.cabin_body_width_m, 0.0);
  for (const Eigen::Vector3d& p : box_) {
    reach_xy_ = std::max(reach_xy_, p.head<2>().norm());
    top_z_ = std::max(top_z_, std::abs(p.z()));
    box_part_.z_max = std::max(box_part_.z_max, std::abs(p.z()));
    box_part_.x_max = std::max(box_part_.x_max, std::abs(p.x()));
    box_part_.y_max = std::max(box_part_.y_max, std::abs(p.y()));
  }
  for (const Part& l : links_)
    for (const Eigen::Vector3d& p : {l.a, l.b}) {
      reach_xy_ = std::max(reach_xy_, p.head<2>().norm() + l.radius_m);
      top_z_ = std::max(top_z_, std::abs(p.z()) + l.radius_m);
    }
  if (trunks_.empty()) return;
  Eigen::Vector2d lo = trunks_.front().position, hi = lo;
  for (const Trunk& t : trunks_) {
    lo = lo.cwiseMin(t.position);
    hi = hi.cwiseMax(t.position);
    max_trunk_radius_ = std::max(max_trunk_radius_, t.radius_m);
  }
  grid_min_ = lo;
  nx_ = static_cast<int>(std::floor((hi.x() - lo.x()) / cell_m_)) + 1;
  ny_ = static_cast<int>(std::floor((hi.y() - lo.y()) / cell_m_)) + 1;
  buckets_.assign(static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_), {});
  for (std::size_t i = 0; i < trunks_.size(); ++i) {
    const int ix = static_cast<int>(std::floor((trunks_[i].position.x() - lo.x()) / cell_m_));
    const int iy = static_cast<int>(std::floor((trunks_[i].position.y() - lo.y()) / cell_m_));
    buckets_[static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(ix)].push_back(i);
  }
}

double DriveBodyCheck::sinTiltBound(const Eigen::Vector2d& position, double& cos_tilt) const {
  cos_tilt = 1.0;
  if (!has_elevation_) return 0.0;
  mapping::CellIndex idx;
  if (!elevation_.index(position, idx)) {
    cos_tilt = 0.0;  // contacts may lie on and off the map: no bound
    return 1.0;
  }
  const float range = range_[static_cast<std::size_t>(idx.y()) * static_cast<std::size_t>(elevation_.cellsX()) +
                             static_cast<std::size_t>(idx.x())];
  // No ground known within the wheels' reach: every contact on the map is unknown, so
  // restingPoses falls back to groundPose, which gives a level base with fewer than three
  // known contacts (contacts off the map are left out there too).
  if (!std::isfinite(range)) return 0.0;
  // The plane's slopes b, c have b^2 + c^2 <= g^2; the pose (roll atan c, pitch -atan b) tilts
  // the base's z by cos(tilt) = cos(roll) cos(pitch) = 1 / sqrt((1 + b^2)(1 + c^2)) >= 1 / (1 + g^2 / 2).
  const double g = slope_per_m_ * static_cast<double>(range);
  cos_tilt = 1.0 / (1.0 + 0.5 * g * g);
  return std::sqrt(std::max(0.0, 1.0 - cos_tilt * cos_tilt));
}

double DriveBodyCheck::tiltBound(const Eigen::Vector2d& position) const {
  double c = 1.0;
  const double s = sinTiltBound(position, c);
  return std::atan2(s, c);
}

double DriveBodyCheck::levelLowerBound(const Eigen::Vector2d& q, double sin_tilt, double cos_tilt) const {
  // A body point p (base frame) on a base tilted by at most t (sin s, cos c) lies in the map's
  // horizontal within |p_z| s + |p_x| (1 - c) + |p_y| (1 - c + s^2) of where the level base has
  // it (the rotation roll-then-pitch of Pose3::fromRpy: its z axis leans s; its x, y axes
  // shorten by 1 - cos and the y axis turns by sin(roll) sin(pitch) <= s^2). So the level
  // outline's distance from `q` (base frame) less each part's most move is a lower bound of
  // the tilted outline's.
  const auto move = [sin_tilt, cos_tilt](const Part& p) {
    return p.z_max * sin_tilt + p.x_max * (1.0 - cos_tilt) + p.y_max * (1.0 - cos_tilt + sin_tilt * sin_tilt);
  };
  const double bx = std::max({box_part_.a.x() - q.x(), 0.0, q.x() - box_part_.b.x()});
  const double by = std::max({box_part_.a.y() - q.y(), 0.0, q.y() - box_part_.b.y()});
  double lower = std::hypot(bx, by) - move(box_part_);
  for (const Part& l : links_) {
    const double lx = std::max({std::min(l.a.x(), l.b.x()) - q.x(), 0.0, q.x() - std::max(l.a.x(), l.b.x())});
    lower = std::min(lower, std::hypot(lx, q.y()) - l.radius_m - move(l));
  }
  return lower;
}

std::vector<std::pair<std::size_t, double>> DriveBodyCheck::distances(const Pose2& pose, double within_m, bool bound,
                                                                      const std::vector<std::size_t>* among) const {
  std::vector<std::pair<std::size_t, double>> out;
  if (trunks_.empty() || (among != nullptr && among->empty())) return out;
  const Eigen::Vector2d b = pose.translation();
  // The tilt bound of the map cell (every heading) first: most trunks near the path are clear
  // of the level body by more than it moves them, and need no resting pose.
  double cos_tilt = 1.0;
  const double sin_tilt = sinTiltBound(b, cos_tilt);
  const double tilted_reach = reach_xy_ + top_z_ * sin_tilt + within_m;
  const double reach = tilted_reach + max_trunk_radius_;
  const int x0 = std::max(0, static_cast<int>(std::floor((b.x() - reach - grid_min_.x()) / cell_m_)));
  const int x1 = std::min(nx_ - 1, static_cast<int>(std::floor((b.x() + reach - grid_min_.x()) / cell_m_)));
  const int y0 = std::max(0, static_cast<int>(std::floor((b.y() - reach - grid_min_.y()) / cell_m_)));
  const int y1 = std::min(ny_ - 1, static_cast<int>(std::floor((b.y() + reach - grid_min_.y()) / cell_m_)));
  const double cy = std::cos(pose.yaw_rad), sy = std::sin(pose.yaw_rad);
  // Per thread, kept between calls: the validity checker calls this for every state.
  thread_local std::vector<std::size_t> candidates;
  candidates.clear();
  const auto consider = [&](std::size_t i) {
    const Trunk& t = trunks_[i];
    const Eigen::Vector2d d = t.position - b;
    if (d.norm() - t.radius_m > tilted_reach) return;
    if (bound) {
      // The level outline's distance less the most the tilt moves each part: a lower bound
      // of the exact distance; clear of `within_m` by it, the trunk needs no exact test.
      const Eigen::Vector2d q(cy * d.x() + sy * d.y(), -sy * d.x() + cy * d.y());  // base frame
      const double lower = levelLowerBound(q, sin_tilt, cos_tilt);
      if (lower - t.radius_m >= within_m) return;
    }
    candidates.push_back(i);
  };
  if (among != nullptr) {
    for (std::size_t i : *among) {
      require(i < trunks_.size(), "DriveBodyCheck: a trunk index beyond the trunks tested");
      consider(i);
    }
  } else {
    for (int iy = y0; iy <= y1; ++iy)
      for (int ix = x0; ix <= x1; ++ix)
        for (std::size_t i : buckets_[static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(ix)])
          consider(i);
  }
  if (candidates.empty()) return out;
  const std::vector<Pose3> rests = has_elevation_ ? restingPosesOn(contacts_, kinematics_, elevation_, layer_, pose)
                                                  : std::vector<Pose3>{Pose3::fromPose2(pose, 0.0)};
  if (bound) {
    // The same bound with the resting poses' own tilt, far below the map cell's worst on most
    // ground: the trunks it clears need no placed body either.
    double s = 0.0, c = 1.0;
    for (const Pose3& rest : rests) {
      const Eigen::Vector3d up = rest.rotation * Eigen::Vector3d::UnitZ();
      s = std::max(s, up.head<2>().norm());
      c = std::min(c, up.z());
    }
    std::size_t kept = 0;
    for (std::size_t i : candidates) {
      const Trunk& t = trunks_[i];
      const Eigen::Vector2d d = t.position - b;
      const double lower = levelLowerBound(Eigen::Vector2d(cy * d.x() + sy * d.y(), -sy * d.x() + cy * d.y()), s, c);
      if (lower - t.radius_m < within_m) candidates[kept++] = i;
    }
    candidates.resize(kept);
    if (candidates.empty()) return out;
  }
  thread_local std::vector<double> best;
  best.assign(candidates.size(), std::numeric_limits<double>::infinity());
  for (std::size_t k = 0; k < rests.size(); ++k) {
    const Pose3& rest = rests[k];
    // Level or planar ground gives the same plane through every three contacts.
    bool seen = false;
    for (std::size_t m = 0; m < k && !seen; ++m)
      seen = rests[m].rotation.angularDistance(rest.rotation) < 1e-9 &&
             std::abs(rests[m].translation.z() - rest.translation.z()) < 1e-9;
    if (seen) continue;
    const Eigen::Isometry3d iso = rest.isometry();
    std::array<Eigen::Vector2d, 8> corners;
    for (std::size_t c = 0; c < corners.size(); ++c) corners[c] = (iso * box_[c]).head<2>();
    std::array<Eigen::Vector2d, 16> hull;
    const std::size_t hull_n = convexHull(corners, hull);
    std::array<std::pair<Eigen::Vector2d, Eigen::Vector2d>, kLinks> segs;
    for (std::size_t l = 0; l < kLinks; ++l) segs[l] = {(iso * links_[l].a).head<2>(), (iso * links_[l].b).head<2>()};
    for (std::size_t j = 0; j < candidates.size(); ++j) {
      const Trunk& t = trunks_[candidates[j]];
      double d = hullDistance(t.position, hull, hull_n) - t.radius_m;
      for (std::size_t l = 0; l < links_.size(); ++l)
        d = std::min(d, segmentDistance(t.position, segs[l].first, segs[l].second) - links_[l].radius_m - t.radius_m);
      best[j] = std::min(best[j], d);
    }
  }
  for (std::size_t j = 0; j < candidates.size(); ++j)
    if (best[j] < within_m) out.emplace_back(candidates[j], best[j]);
  return out;
}

std::vector<std::pair<std::size_t, double>> DriveBodyCheck::near(const Pose2& pose) const {
  return distances(pose, config_.clearance_m, true);
}

std::vector<std::size_t> DriveBodyCheck::refusing(const Pose2& pose, const Start* start,
                                                  const std::vector<std::size_t>* among) const {
  constexpr double kNoiseM = 1e-6;  // the start pose itself passes its own allowance
  std::vector<std::size_t> out;
  for (const auto& [i, d] : distances(pose, config_.clearance_m, true, among)) {
    double need = config_.clearance_m;
    if (start != nullptr)
      for (const auto& [j, d0] : start->near)
        if (j == i) need = std::min(need, d0 - kNoiseM);
    if (d < need) out.push_back(i);
  }
  return out;
}

bool DriveBodyCheck::isFree(const Pose2& pose, const Start* start, const std::vector<std::size_t>* among) const {
  return refusing(pose, start, among).empty();
}

double DriveBodyCheck::clearance(const Pose2& pose) const {
  double least = std::numeric_limits<double>::infinity();
  for (const auto& [i, d] : distances(pose, 1e3, false)) least = std::min(least, d);
  return least;
}

}  // namespace sylva::planning
