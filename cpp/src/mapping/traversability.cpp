#include "sylva/mapping/traversability.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "sylva/core/error.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/mapping/map_corrections.hpp"

namespace sylva::mapping {

std::string toString(UnknownPolicy policy) {
  switch (policy) {
    case UnknownPolicy::Obstacle: return "obstacle";
    case UnknownPolicy::Free: return "free";
    case UnknownPolicy::Ignore: return "ignore";
  }
  return "ignore";
}

UnknownPolicy unknownPolicyFromString(const std::string& name) {
  if (name == "obstacle") return UnknownPolicy::Obstacle;
  if (name == "free") return UnknownPolicy::Free;
  if (name == "ignore") return UnknownPolicy::Ignore;
  throw InvalidArgument("TraversabilityConfig.unknown_policy: '" + name +
                        "' is not one of 'obstacle', 'free', 'ignore'");
}

void TraversabilityConfig::visitFields(FieldVisitor& v) {
  v.field("elevation_layer", elevation_layer);
  v.field("patch_radius_m", patch_radius_m);
  v.field("step_first_radius_m", step_first_radius_m);
  v.field("critical_slope_deg", critical_slope_deg);
  v.field("critical_step_m", critical_step_m);
  v.field("critical_roughness_m", critical_roughness_m);
  v.field("step_critical_cells", step_critical_cells);
  v.field("step_relative_to_plane", step_relative_to_plane);
  v.field("weight_slope", weight_slope);
  v.field("weight_step", weight_step);
  v.field("weight_roughness", weight_roughness);
  v.field("unknown_policy", unknown_policy);
  v.field("min_known_fraction", min_known_fraction);
}

void TraversabilityConfig::validate() const {
  auto positive = [](double value, const char* name) {
    require(std::isfinite(value) && value > 0.0,
            std::string("TraversabilityConfig.") + name + " must be finite and > 0, got " + std::to_string(value));
  };
  auto nonNegative = [](double value, const char* name) {
    require(std::isfinite(value) && value >= 0.0,
            std::string("TraversabilityConfig.") + name + " must be finite and >= 0, got " + std::to_string(value));
  };
  require(!elevation_layer.empty(), "TraversabilityConfig.elevation_layer must not be empty");
  positive(patch_radius_m, "patch_radius_m");
  nonNegative(step_first_radius_m, "step_first_radius_m");
  positive(critical_slope_deg, "critical_slope_deg");
  require(critical_slope_deg <= 90.0, "TraversabilityConfig.critical_slope_deg must be <= 90, got " +
                                          std::to_string(critical_slope_deg));
  positive(critical_step_m, "critical_step_m");
  positive(critical_roughness_m, "critical_roughness_m");
  require(step_critical_cells >= 1, "TraversabilityConfig.step_critical_cells must be >= 1, got " +
                                        std::to_string(step_critical_cells));
  nonNegative(weight_slope, "weight_slope");
  nonNegative(weight_step, "weight_step");
  nonNegative(weight_roughness, "weight_roughness");
  require(weight_slope + weight_step + weight_roughness > 0.0,
          "TraversabilityConfig: weight_slope + weight_step + weight_roughness must be > 0");
  unknownPolicyFromString(unknown_policy);
  require(std::isfinite(min_known_fraction) && min_known_fraction >= 0.0 && min_known_fraction <= 1.0,
          "TraversabilityConfig.min_known_fraction must be in [0, 1], got " + std::to_string(min_known_fraction));
}

namespace {

struct Offset {
  int dx, dy;
  double px, py;  // metres from the patch centre
};

// Cells whose centres are within radius_m of a cell centre (the centre itself included).
std::vector<Offset> discOffsets(double radius_m, double resolution_m) {
  const int r = static_cast<int>(std::floor(radius_m / resolution_m + 1e-9));
  const double r2 = radius_m * radius_m * (1.0 + 1e-9);
  std::vector<Offset> out;
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) {
      const double px = dx * resolution_m;
      const double py = dy * resolution_m;
      if (px * px + py * py <= r2) out.push_back({dx, dy, px, py});
    }
  }
  return out;
}

double score(double value, double critical) { return std::clamp(1.0 - value / critical, 0.0, 1.0); }

}  // namespace

// The patch always covers at least the 3 x 3 neighbourhood, so that a coarse map (an airborne
// cloud at 1 m, where 0.3 m would leave only the centre cell) still gets a plane fit; at the
// paper's 0.1 m cells the 0.3 m patch is larger and unaffected.
double TraversabilityConfig::patchRadiusAt(double resolution_m) const {
  return std::max(patch_radius_m, resolution_m * std::sqrt(2.0));
}

// The first step window must reach the neighbouring cells, or every step height is 0 and
// nothing is an obstacle by its step (at 0.2 m cells the default 0.15 m window would hold only
// the centre cell and no trunk would come out as an obstacle). A window that holds no neighbour
// (radius below one cell) becomes the 8-neighbourhood, the default's window at the paper's
// 0.1 m cells; a radius of one cell or more is kept as configured.
double TraversabilityConfig::stepFirstRadiusAt(double resolution_m) const {
  return step_first_radius_m < resolution_m ? resolution_m * std::sqrt(2.0) : step_first_radius_m;
}

Traversability::Traversability(TraversabilityConfig config) : config_(std::move(config)) { config_.validate(); }

TraversabilityResult Traversability::compute(GridMap& map, const MapCorrections* corrections) const {
  Stopwatch watch;
  const TraversabilityConfig& c = config_;
  const Layer& elevation_layer = map.get(c.elevation_layer);
  const int nx = map.cellsX();
  const int ny = map.cellsY();
  const UnknownPolicy policy = c.unknownPolicy();
  const std::vector<Offset> patch = discOffsets(c.patchRadiusAt(map.resolution()), map.resolution());
  const std::vector<Offset> first = discOffsets(c.stepFirstRadiusAt(map.resolution()), map.resolution());

  // Copies of the inputs so that the elevation layer may be replaced safely and the output
  // layers can be added (which may rehash the layer map) before the loops.
  const Layer elevation = elevation_layer;
  Layer step_first(ny, nx);
  Layer slope(ny, nx), roughness(ny, nx), step(ny, nx), trav(ny, nx);
  const float* e = elevation.data();
  float* s1 = step_first.data();
  float* slope_out = slope.data();
  float* rough_out = roughness.data();
  float* step_out = step.data();
  float* trav_out = trav.data();
  const float nan = kUnknown;

  auto inside = [nx, ny](int x, int y) {
    return static_cast<unsigned>(x) < static_cast<unsigned>(nx) && static_cast<unsigned>(y) < static_cast<unsigned>(ny);
  };
  auto at = [nx](int x, int y) { return static_cast<std::size_t>(y) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(x); };

  const double cell_area2 = std::pow(map.resolution(), 4);

  // Pass 1 (Wermelinger's step filter, first window): largest height difference among the
  // known cells near each cell. Cells are independent, so any row split gives the same result.
  tbb::parallel_for(tbb::blocked_range<int>(0, ny), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y < rows.end(); ++y) {
      for (int x = 0; x < nx; ++x) {
        // Optionally relative to the window's least-squares plane (coarse cells, where the
        // slope alone spans more than a step across the window): h1 = range of z - a x - b y.
        double a = 0.0, b = 0.0;
        if (c.step_relative_to_plane) {
          double n = 0, sx = 0, sy = 0, sz = 0, sxx = 0, sxy = 0, syy = 0, sxz = 0, syz = 0;
          float zref = nan;
          for (const Offset& o : first) {
            const int xx = x + o.dx, yy = y + o.dy;
            if (!inside(xx, yy) || std::isnan(e[at(xx, yy)])) continue;
            if (std::isnan(zref)) zref = e[at(xx, yy)];
            const double z = static_cast<double>(e[at(xx, yy)]) - static_cast<double>(zref);
            n += 1;
            sx += o.px, sy += o.py, sz += z, sxx += o.px * o.px, sxy += o.px * o.py, syy += o.py * o.py;
            sxz += o.px * z, syz += o.py * z;
          }
          if (n >= 3) {
            const double cxx = sxx / n - sx * sx / (n * n), cxy = sxy / n - sx * sy / (n * n), cyy = syy / n - sy * sy / (n * n);
            const double cxz = sxz / n - sx * sz / (n * n), cyz = syz / n - sy * sz / (n * n);
            const double det = cxx * cyy - cxy * cxy;
            if (det > 1e-12 * cell_area2) {
              a = (cyy * cxz - cxy * cyz) / det;
              b = (cxx * cyz - cxy * cxz) / det;
            }
          }
        }
        double lo = std::numeric_limits<double>::infinity();
        double hi = -lo;
        for (const Offset& o : first) {
          const int xx = x + o.dx, yy = y + o.dy;
          if (!inside(xx, yy)) continue;
          const float z = e[at(xx, yy)];
          if (std::isnan(z)) continue;
          const double r = static_cast<double>(z) - a * o.px - b * o.py;
          lo = std::min(lo, r);
          hi = std::max(hi, r);
        }
        s1[at(x, y)] = hi >= lo ? static_cast<float>(hi - lo) : nan;
      }
    }
  });

  const double crit_slope_rad = c.critical_slope_deg * M_PI / 180.0;
  const double weight_sum = c.weight_slope + c.weight_step + c.weight_roughness;
  const double step_cells = static_cast<double>(c.step_critical_cells);

  // Pass 2: plane fit, roughness, the second step window and the combined score, per cell.
  // The plane z = a x + b y + c is fitted by least squares from the patch's moments
  // (closed form; the patch offsets are metres from the cell centre, heights relative to
  // the first known height, so there is no cancellation).
  int reach = 0;  // cells within `reach` of the border need bounds checks
  for (const Offset& o : patch) reach = std::max({reach, std::abs(o.dx), std::abs(o.dy)});
  std::vector<std::ptrdiff_t> linear;  // offsets into the row-major layers, for interior cells
  for (const Offset& o : patch) linear.push_back(static_cast<std::ptrdiff_t>(o.dy) * nx + o.dx);

  auto evaluate = [&](int x, int y, bool border) {
    const std::size_t i = at(x, y);
    int n_total = 0, n_known = 0, n_over = 0;
    double step_max = 0.0;
    float z0 = 0.0f;
    double sx = 0, sy = 0, sz = 0, sxx = 0, sxy = 0, sxz = 0, syy = 0, syz = 0, szz = 0;
    for (std::size_t k = 0; k < patch.size(); ++k) {
      const Offset& o = patch[k];
      std::size_t j;
      if (border) {
        const int xx = x + o.dx, yy = y + o.dy;
        if (!inside(xx, yy)) continue;  // outside the map is not part of the patch (not "unknown")
        j = at(xx, yy);
      } else {
        j = static_cast<std::size_t>(static_cast<std::ptrdiff_t>(i) + linear[k]);
      }
      ++n_total;
      const float zf = e[j];
      if (std::isnan(zf)) continue;
      if (n_known == 0) z0 = zf;
      ++n_known;
      const double z = static_cast<double>(zf) - static_cast<double>(z0);
      sx += o.px;
      sy += o.py;
      sz += z;
      sxx += o.px * o.px;
      sxy += o.px * o.py;
      sxz += o.px * z;
      syy += o.py * o.py;
      syz += o.py * z;
      szz += z * z;
      const float h = s1[j];
      step_max = std::max(step_max, static_cast<double>(h));
      n_over += static_cast<double>(h) > c.critical_step_m ? 1 : 0;
    }
    const bool centre_known = !std::isnan(e[i]);
    bool valid = n_known >= 3;
    if (policy == UnknownPolicy::Ignore) valid = valid && n_known >= c.min_known_fraction * n_total;
    double det = 0.0, cxx = 0, cxy = 0, cyy = 0, cxz = 0, cyz = 0, czz = 0;
    if (valid) {
      const double n = n_known;
      const double mx = sx / n, my = sy / n, mz = sz / n;
      cxx = sxx / n - mx * mx;
      cxy = sxy / n - mx * my;
      cyy = syy / n - my * my;
      cxz = sxz / n - mx * mz;
      cyz = syz / n - my * mz;
      czz = szz / n - mz * mz;
      det = cxx * cyy - cxy * cxy;
      // Collinear known cells do not define a plane.
      valid = det > 1e-12 * cell_area2;
    }
    if (!valid) {
      slope_out[i] = rough_out[i] = step_out[i] = nan;
      trav_out[i] = policy == UnknownPolicy::Ignore ? nan : (policy == UnknownPolicy::Free ? 1.0f : 0.0f);
      return;
    }
    const double n = n_known;
    const double a = (cyy * cxz - cxy * cyz) / det;
    const double b = (cxx * cyz - cxy * cxz) / det;
    const double gradient2 = a * a + b * b;
    const double slope_rad = std::atan(std::sqrt(gradient2));
    // Residual variance in z; times cos(slope) = distance to the plane; n - 1: sample std-dev.
    const double residual = std::max(0.0, czz - a * cxz - b * cyz);
    const double rough_m = std::sqrt(residual * n / (n - 1.0) / (1.0 + gradient2));
    // Second step window: the full step only where enough cells exceed the critical
    // step, which suppresses single-cell spikes (Wermelinger 2016).
    const double step_m = std::min(step_max, static_cast<double>(n_over) / step_cells * step_max);
    slope_out[i] = static_cast<float>(slope_rad);
    rough_out[i] = static_cast<float>(rough_m);
    step_out[i] = static_cast<float>(step_m);
    double t = (c.weight_slope * score(slope_rad, crit_slope_rad) + c.weight_step * score(step_m, c.critical_step_m) +
                c.weight_roughness * score(rough_m, c.critical_roughness_m)) /
               weight_sum;
    if (policy == UnknownPolicy::Obstacle && (!centre_known || n_known < n_total)) t = 0.0;
    trav_out[i] = static_cast<float>(t);
  };

  tbb::parallel_for(tbb::blocked_range<int>(0, ny), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y < rows.end(); ++y) {
      const bool border_row = y < reach || y >= ny - reach;
      for (int x = 0; x < nx; ++x) evaluate(x, y, border_row || x < reach || x >= nx - reach);
    }
  });

  map.add(layers::kSlope, slope);
  map.add(layers::kRoughness, roughness);
  map.add(layers::kStepHeight, step);
  map.add(layers::kTraversability, trav);

  TraversabilityResult result;
  result.cells = map.cellCount();
  if (corrections != nullptr) result.corrected_cells = corrections->apply(map, layers::kTraversability);
  const Layer& out = map.get(layers::kTraversability);
  result.cells_known = static_cast<std::size_t>(out.array().isFinite().count());
  result.time_s = watch.elapsedSeconds();
  return result;
}

}  // namespace sylva::mapping
