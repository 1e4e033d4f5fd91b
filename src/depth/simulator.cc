#include "kinemo/depth/simulator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "kinemo/core/error.h"

namespace kinemo::depth {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Build factor range drawn per recording when build_scale = 0: slim to broad adults.
constexpr double kMinBuildScale = 0.85;
constexpr double kMaxBuildScale = 1.2;
// Lowest joint to floor: the ankle or toe joint centre sits ~4 cm above the floor.
constexpr double kLowestJointAboveFloorM = 0.04;
// Pre-drawn standard normals for the per-pixel noise (a table lookup per pixel keeps a
// 640 x 480 frame within the speed target; the table is far larger than one frame's
// correlation scale, and start offsets are random per frame).
constexpr int kNormalTableSize = 1 << 16;

// xorshift64*: a fast generator for per-pixel decisions (Vigna 2016).
struct FastRng {
  std::uint64_t state;
  std::uint64_t Next() {
    state ^= state >> 12;
    state ^= state << 25;
    state ^= state >> 27;
    return state * 0x2545F4914F6CDD1DULL;
  }
  float Uniform() { return static_cast<float>(Next() >> 40) * (1.0f / 16777216.0f); }
};

std::vector<float>& NormalTable() {
  static std::vector<float> table = [] {
    std::mt19937_64 rng(20120214);  // fixed: the table is part of the model, not of a run
    std::normal_distribution<float> normal;
    std::vector<float> t(kNormalTableSize);
    for (auto& v : t) v = normal(rng);
    return t;
  }();
  return table;
}

}  // namespace

bool SimulatorOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error) *error = what;
    return false;
  };
  if (!(distance_m >= 0.5 && distance_m <= 10.0)) return fail("distance_m must be in [0.5, 10] m");
  if (!(angle_deg >= -180.0 && angle_deg <= 180.0)) return fail("angle_deg must be in [-180, 180]");
  if (!(camera_height_m > 0.0 && camera_height_m < 5.0)) return fail("camera_height_m must be in (0, 5) m");
  if (!(wall_behind_subject_m > 0.3)) return fail("wall_behind_subject_m must exceed 0.3 m (the body's depth)");
  if (width < 16 || height < 16 || width > 4096 || height > 4096) return fail("image size must be 16..4096 px");
  if (!(focal_px > 0.0 && color_focal_px > 0.0)) return fail("focal lengths must be positive");
  if (!(baseline_m > 0.0)) return fail("baseline_m must be positive");
  if (!(noise_coefficient_per_m >= 0.0)) return fail("noise_coefficient_per_m must be >= 0");
  if (!(correlated_noise_fraction >= 0.0 && correlated_noise_fraction <= 1.0))
    return fail("correlated_noise_fraction must be in [0, 1]");
  if (noise_cell_px < 1) return fail("noise_cell_px must be >= 1");
  if (!(disparity_step_px >= 0.0)) return fail("disparity_step_px must be >= 0 (0 = no quantisation)");
  if (!(edge_jump_m > 0.0)) return fail("edge_jump_m must be positive");
  for (double p : {edge_dropout_probability, random_dropout_probability, miss_probability})
    if (!(p >= 0.0 && p <= 1.0)) return fail("probabilities must be in [0, 1]");
  if (!(min_range_m > 0.0 && max_range_m > min_range_m)) return fail("need 0 < min_range_m < max_range_m");
  if (!(keypoint_noise_m >= 0.0 && occlusion_margin_m >= 0.0 && occluded_noise_factor >= 1.0))
    return fail("keypoint noise and occlusion settings must be non-negative (noise factor >= 1)");
  if (body != BodyModel::kAnatomical && body != BodyModel::kCapsules) return fail("body must be anatomical or capsules");
  if (!(occluded_confidence_factor > 0.0 && occluded_confidence_factor <= 1.0))
    return fail("occluded_confidence_factor must be in (0, 1]");
  if (!(min_confidence > 0.0 && max_confidence <= 1.0 && min_confidence <= max_confidence))
    return fail("need 0 < min_confidence <= max_confidence <= 1");
  if (!(build_scale == 0.0 || (build_scale >= 0.5 && build_scale <= 2.0)))
    return fail("build_scale must be 0 (random) or in [0.5, 2]");
  return true;
}

DepthCameraSimulator::DepthCameraSimulator(const Motion& motion, SimulatorOptions options)
    : motion_(motion), options_(options), rng_(options.seed) {
  std::string error;
  if (!options_.IsValid(&error)) throw InvalidArgument("SimulatorOptions: " + error);
  if (motion.empty()) throw InvalidArgument("simulator: the motion has no frames");
  const auto& layout = motion.layout();
  for (CoreJoint j : {CoreJoint::kLeftHip, CoreJoint::kRightHip, CoreJoint::kLeftShoulder,
                      CoreJoint::kRightShoulder, CoreJoint::kPelvis})
    if (!layout.core(j).available())
      throw InvalidArgument(fmt::format("simulator: layout {} has no {} joint; the body model needs the "
                                        "common core (hips, shoulders, pelvis)",
                                        layout.id(), ToString(j)));
  if (options_.build_scale > 0.0)
    build_scale_ = options_.build_scale;
  else if (options_.body == BodyModel::kCapsules)
    build_scale_ = std::uniform_real_distribution<double>(kMinBuildScale, kMaxBuildScale)(rng_);
  else  // one body per subject: the same person in every recording made with this seed
    build_scale_ = DrawAnatomicalBodyScale(options_.seed ^ SubjectSeed(motion.metadata.subject));

  // The subject: mean hip centre, facing direction from the first frame with hips, floor
  // below the lowest joint.
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  int centre_frames = 0;
  double lowest = std::numeric_limits<double>::infinity();
  std::optional<Eigen::Vector3d> left_dir;
  for (int f = 0; f < motion.num_frames(); ++f) {
    if (auto p = motion.CorePosition(f, CoreJoint::kPelvis)) centre += *p, ++centre_frames;
    for (int j = 0; j < motion.num_joints(); ++j)
      if (!motion.is_missing(f, j)) lowest = std::min(lowest, motion.position(f, j).y());
    if (!left_dir) {
      const auto l = motion.CorePosition(f, CoreJoint::kLeftHip);
      const auto r = motion.CorePosition(f, CoreJoint::kRightHip);
      const auto ls = motion.CorePosition(f, CoreJoint::kLeftShoulder);
      const auto rs = motion.CorePosition(f, CoreJoint::kRightShoulder);
      if (l && r && ls && rs) left_dir = (*l - *r) + (*ls - *rs);
    }
  }
  if (centre_frames == 0 || !left_dir)
    throw InvalidArgument("simulator: no frame shows the hips and shoulders; cannot place the camera");
  centre /= centre_frames;
  const Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  Eigen::Vector3d left = *left_dir - left_dir->dot(up) * up;
  if (left.norm() < 1e-6) throw InvalidArgument("simulator: the hips are vertical in the first frame");
  left.normalize();
  // +Y up, right-handed: facing direction = left x up (a body facing +Z has its left at +X).
  forward_ = left.cross(up).normalized();
  const double floor_y = lowest - kLowestJointAboveFloorM;

  // Camera: rotate the facing direction by the viewing angle about +Y (positive angles move
  // the camera towards the subject's left), place it at the distance, look at the hip centre.
  const double angle = options_.angle_deg * kPi / 180.0;
  const Eigen::Vector3d view_from = Eigen::AngleAxisd(angle, up) * forward_;
  const Eigen::Vector3d camera_position(centre.x() + view_from.x() * options_.distance_m,
                                        floor_y + options_.camera_height_m,
                                        centre.z() + view_from.z() * options_.distance_m);
  const Eigen::Vector3d z_axis = (centre - camera_position).normalized();
  const Eigen::Vector3d x_axis = z_axis.cross(up).normalized();
  const Eigen::Vector3d y_axis = z_axis.cross(x_axis);
  RigidTransform world_T_camera;
  world_T_camera.rotation.col(0) = x_axis;
  world_T_camera.rotation.col(1) = y_axis;
  world_T_camera.rotation.col(2) = z_axis;
  world_T_camera.translation_m = camera_position;
  camera_T_world_ = world_T_camera.Inverse();

  const double cx = (options_.width - 1) / 2.0, cy = (options_.height - 1) / 2.0;
  calibration_.depth_camera = PinholeCamera(options_.width, options_.height, options_.focal_px, options_.focal_px,
                                            cx, cy, options_.distortion);
  calibration_.camera_to_world = world_T_camera;
  if (options_.color_camera) {
    calibration_.color_camera = PinholeCamera(options_.width, options_.height, options_.color_focal_px,
                                              options_.color_focal_px, cx, cy);
    // The colour camera sits color_offset_m to the depth camera's right (+x): a depth-camera
    // point p is at p - offset in the colour camera.
    calibration_.depth_to_color.translation_m = Eigen::Vector3d(-options_.color_offset_m, 0, 0);
  }

  // Per-pixel unit rays (distortion included) and the static background: the floor and a
  // wall behind the subject, perpendicular to the horizontal viewing direction.
  const int n = options_.width * options_.height;
  rays_.resize(n);
  background_.assign(n, 0.0f);
  Eigen::Vector3d view_horizontal = -view_from;
  const Eigen::Vector3d wall_point = centre + view_horizontal * options_.wall_behind_subject_m;
  struct Plane {
    Eigen::Vector3d normal;  // camera frame
    double offset;           // normal . x = offset
  };
  auto to_camera_plane = [&](const Eigen::Vector3d& normal_world, const Eigen::Vector3d& point_world) {
    const Eigen::Vector3d nc = camera_T_world_.rotation * normal_world;
    return Plane{nc, nc.dot(camera_T_world_ * point_world)};
  };
  const Plane planes[] = {to_camera_plane(view_horizontal, wall_point),
                          to_camera_plane(up, Eigen::Vector3d(0, floor_y, 0))};
  for (int v = 0; v < options_.height; ++v)
    for (int u = 0; u < options_.width; ++u) {
      const Eigen::Vector3d ray = calibration_.depth_camera.Ray(Eigen::Vector2d(u, v));
      rays_[v * options_.width + u] = Eigen::Vector2f(static_cast<float>(ray.x()), static_cast<float>(ray.y()));
      double z_best = 0.0;
      for (const Plane& plane : planes) {
        const double denom = plane.normal.dot(ray);
        if (std::abs(denom) < 1e-12) continue;
        const double z = plane.offset / denom;  // ray has z = 1, so the scale is the depth
        if (z > 0.0 && (z_best == 0.0 || z < z_best)) z_best = z;
      }
      background_[v * options_.width + u] = static_cast<float>(z_best);
    }
  clean_.resize(n);
  part_of_pixel_.resize(n);

  std::vector<std::uint32_t> core_bits(layout.num_joints(), 0);
  for (int c = 0; c < kNumCoreJoints; ++c) {
    const auto& source = layout.core(static_cast<CoreJoint>(c));
    if (source.available() && !source.is_midpoint()) core_bits[source.joint_a] |= 1u << c;
  }
  joint_core_bits_.assign(layout.num_joints(), 0);
  for (int j = 0; j < layout.num_joints(); ++j)
    for (int k = j; k >= 0 && joint_core_bits_[j] == 0; k = layout.parent(k)) joint_core_bits_[j] = core_bits[k];
}

bool DepthCameraSimulator::PixelBox(const Eigen::Vector3d& pa, const Eigen::Vector3d& pb, double r, int* u0_out,
                                    int* u1_out, int* v0_out, int* v1_out) const {
  const auto& camera = calibration_.depth_camera;
  const int width = options_.width, height = options_.height;
  // Pixel bounding box from the projections of the part's axis-aligned box corners.
  const Eigen::Vector3d lo = pa.cwiseMin(pb).array() - r;
  const Eigen::Vector3d hi = pa.cwiseMax(pb).array() + r;
  if (hi.z() <= PinholeCamera::kMinDepthM) return false;
  int u0 = 0, u1 = width - 1, v0 = 0, v1 = height - 1;
  if (lo.z() > 0.05) {
    double umin = 1e18, umax = -1e18, vmin = 1e18, vmax = -1e18;
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector3d corner((c & 1) ? hi.x() : lo.x(), (c & 2) ? hi.y() : lo.y(), (c & 4) ? hi.z() : lo.z());
      const auto p = camera.Project(corner);
      if (!p) continue;
      umin = std::min(umin, p->x()), umax = std::max(umax, p->x());
      vmin = std::min(vmin, p->y()), vmax = std::max(vmax, p->y());
    }
    constexpr double kMarginPx = 2.0;  // distortion bends box edges slightly
    u0 = std::max(0, static_cast<int>(std::floor(umin - kMarginPx)));
    u1 = std::min(width - 1, static_cast<int>(std::ceil(umax + kMarginPx)));
    v0 = std::max(0, static_cast<int>(std::floor(vmin - kMarginPx)));
    v1 = std::min(height - 1, static_cast<int>(std::ceil(vmax + kMarginPx)));
  }
  *u0_out = u0, *u1_out = u1, *v0_out = v0, *v1_out = v1;
  return true;
}

void DepthCameraSimulator::RasteriseRoundCone(const BodyPart& part_world, std::int16_t part) {
  const Eigen::Vector3d pa = camera_T_world_ * part_world.a;
  const Eigen::Vector3d pb = camera_T_world_ * part_world.b;
  const int width = options_.width;
  int u0, u1, v0, v1;
  if (!PixelBox(pa, pb, part_world.BoundingRadius(), &u0, &u1, &v0, &v1)) return;
  const double ra = part_world.radius_a_m, rb = part_world.radius_b_m;
  const double rr = ra - rb;
  const Eigen::Vector3d ba = pb - pa;
  const double baba = ba.squaredNorm();
  if (ra != rb && baba > rr * rr + 1e-12) {
    // Round cone (the convex hull of two spheres; I. Quilez, "rounded cone intersection"),
    // ray from the camera with unit direction n = d / |d|, d = (x, y, 1): depth z = t / |d|.
    const Eigen::Vector3d oa = -pa, ob = -pb;
    const double m0 = baba, m1 = ba.dot(oa), m5 = oa.squaredNorm(), m7 = ob.squaredNorm();
    const double d2 = m0 - rr * rr;
    const double k0 = d2 * m5 - m1 * m1 + m1 * rr * ra * 2.0 - m0 * ra * ra;
    for (int v = v0; v <= v1; ++v) {
      const std::ptrdiff_t row = static_cast<std::ptrdiff_t>(v) * width;
      const Eigen::Vector2f* ray_row = rays_.data() + static_cast<std::ptrdiff_t>(v) * width;
      for (int u = u0; u <= u1; ++u) {
        const Eigen::Vector3d d(ray_row[u].x(), ray_row[u].y(), 1.0);
        const double inverse_norm = 1.0 / d.norm();
        const Eigen::Vector3d n = d * inverse_norm;
        const double m2 = ba.dot(n), m3 = n.dot(oa), m6 = n.dot(ob);
        const double k2 = d2 - m2 * m2;
        const double k1 = d2 * m3 - m1 * m2 + m2 * rr * ra;
        const double h = k1 * k1 - k0 * k2;
        if (h < 0.0) continue;  // misses the infinite cone that holds both spheres
        double t = -1.0;
        if (std::abs(k2) > 1e-12) {
          const double tc = (-std::sqrt(h) - k1) / k2;
          const double y = m1 - ra * rr + tc * m2;
          if (y > 0.0 && y < d2) t = tc;
        }
        if (t < 0.0) {  // the end spheres: the nearer entry
          const double h1 = m3 * m3 - m5 + ra * ra;
          const double h2 = m6 * m6 - m7 + rb * rb;
          double best = -1.0;
          if (h1 > 0.0) best = -m3 - std::sqrt(h1);
          if (h2 > 0.0) {
            const double t2 = -m6 - std::sqrt(h2);
            if (best < 0.0 || t2 < best) best = t2;
          }
          t = best;
        }
        if (t <= 0.0) continue;
        KeepNearer(row + u, t * inverse_norm, part);
      }
    }
    return;
  }
  // Equal radii: a capsule (one sphere inside the other: the larger sphere alone).
  const double r = std::max(ra, rb);
  const Eigen::Vector3d qa = ra == rb || ra > rb ? pa : pb;
  const Eigen::Vector3d qb = ra == rb || rb > ra ? pb : pa;
  RasteriseCapsule(qa, qb, r, u0, u1, v0, v1, part);
}

void DepthCameraSimulator::RasteriseCapsule(const Eigen::Vector3d& pa, const Eigen::Vector3d& pb, double r, int u0,
                                            int u1, int v0, int v1, std::int16_t part) {
  const int width = options_.width;
  // Ray-capsule intersection (I. Quilez, "capsule intersection"), ray origin at the camera,
  // direction d = (x, y, 1) not normalised: t is then the depth z directly.
  const Eigen::Vector3d ba = pb - pa;
  const Eigen::Vector3d oa = -pa;
  const double baba = ba.squaredNorm();
  const double baoa = ba.dot(oa);
  const double oaoa = oa.squaredNorm();
  const double r2 = r * r;
  const Eigen::Vector3d ob = -pb;
  const double obob = ob.squaredNorm();
  for (int v = v0; v <= v1; ++v) {
    const std::ptrdiff_t row = static_cast<std::ptrdiff_t>(v) * width;
    const Eigen::Vector2f* ray_row = rays_.data() + static_cast<std::ptrdiff_t>(v) * width;
    for (int u = u0; u <= u1; ++u) {
      const Eigen::Vector3d d(ray_row[u].x(), ray_row[u].y(), 1.0);
      const double dd = d.squaredNorm();
      double t = -1.0;
      if (baba > 1e-12) {
        const double bard = ba.dot(d);
        const double rdoa = d.dot(oa);
        const double a = baba * dd - bard * bard;
        const double b = baba * rdoa - baoa * bard;
        const double c = baba * oaoa - baoa * baoa - r2 * baba;
        const double h = b * b - a * c;
        if (h < 0.0) continue;
        if (a > 1e-12) {
          const double tc = (-b - std::sqrt(h)) / a;
          const double y = baoa + tc * bard;
          if (y > 0.0 && y < baba) t = tc;
        }
        if (t < 0.0) {
          // Sphere caps: |t d - p|^2 = r^2 for the nearer end.
          const double y = baoa + ((a > 1e-12) ? (-b - std::sqrt(h)) / a : 0.0) * bard;
          const bool cap_a = y <= 0.0;
          const Eigen::Vector3d& o = cap_a ? oa : ob;
          const double bq = d.dot(o);
          const double cq = (cap_a ? oaoa : obob) - r2;
          const double hq = bq * bq - dd * cq;
          if (hq > 0.0) t = (-bq - std::sqrt(hq)) / dd;
        }
      } else {
        const double bq = d.dot(oa);
        const double hq = bq * bq - dd * (oaoa - r2);
        if (hq > 0.0) t = (-bq - std::sqrt(hq)) / dd;
      }
      KeepNearer(row + u, t, part);
    }
  }
}

void DepthCameraSimulator::RasteriseEllipticCylinder(const BodyPart& part_world, std::int16_t part) {
  const Eigen::Vector3d pa = camera_T_world_ * part_world.a;
  const Eigen::Vector3d pb = camera_T_world_ * part_world.b;
  const int width = options_.width;
  int u0, u1, v0, v1;
  if (!PixelBox(pa, pb, part_world.BoundingRadius(), &u0, &u1, &v0, &v1)) return;
  // In the cylinder's frame scaled to a unit circle (x across / half width, z front-back /
  // half depth, y along the axis in metres) the ray t d from the camera is still linear in
  // t, and with d = (x, y, 1) t is the depth z.
  const double length = (pb - pa).norm();
  if (length < 1e-9) return;
  const Eigen::Vector3d axis = (pb - pa) / length;
  const Eigen::Vector3d across = camera_T_world_.rotation * part_world.lateral / part_world.half_width_m;
  const Eigen::Vector3d front = axis.cross(camera_T_world_.rotation * part_world.lateral) / part_world.half_depth_m;
  const double ox = -pa.dot(across), oy = -pa.dot(axis), oz = -pa.dot(front);
  const double oo = ox * ox + oz * oz - 1.0;
  for (int v = v0; v <= v1; ++v) {
    const std::ptrdiff_t row = static_cast<std::ptrdiff_t>(v) * width;
    const Eigen::Vector2f* ray_row = rays_.data() + static_cast<std::ptrdiff_t>(v) * width;
    for (int u = u0; u <= u1; ++u) {
      const Eigen::Vector3d d(ray_row[u].x(), ray_row[u].y(), 1.0);
      const double dx = d.dot(across), dy = d.dot(axis), dz = d.dot(front);
      const double qa = dx * dx + dz * dz, qb = ox * dx + oz * dz;
      const double h = qb * qb - qa * oo;
      if (h < 0.0) continue;  // misses the infinite cylinder, so the ends too
      double t = -1.0;
      if (qa > 1e-12) {
        const double ts = (-qb - std::sqrt(h)) / qa;
        const double y = oy + ts * dy;
        if (y >= 0.0 && y <= length) t = ts;
      }
      if (t < 0.0 && std::abs(dy) > 1e-12) {  // through a flat end: the nearer one inside its ellipse
        for (double end : {0.0, length}) {
          const double te = (end - oy) / dy;
          const double x = ox + te * dx, z = oz + te * dz;
          if (te > 0.0 && x * x + z * z <= 1.0 && (t < 0.0 || te < t)) t = te;
        }
      }
      KeepNearer(row + u, t, part);
    }
  }
}

bool DepthCameraSimulator::OwnSurfaceVisible(const std::vector<BodyPart>& parts, int joint,
                                            const Eigen::Vector3d& joint_world, const Eigen::Vector3d& joint_camera,
                                            const Eigen::Vector2d& pixel, double reach_m) const {
  const int width = options_.width, height = options_.height;
  const double radius_px = std::max(1.0, options_.focal_px * reach_m / joint_camera.z());
  const int u0 = std::max(0, static_cast<int>(std::floor(pixel.x() - radius_px)));
  const int u1 = std::min(width - 1, static_cast<int>(std::ceil(pixel.x() + radius_px)));
  const int v0 = std::max(0, static_cast<int>(std::floor(pixel.y() - radius_px)));
  const int v1 = std::min(height - 1, static_cast<int>(std::ceil(pixel.y() + radius_px)));
  const double reach2 = reach_m * reach_m;
  for (int v = v0; v <= v1; ++v)
    for (int u = u0; u <= u1; ++u) {
      const int i = v * width + u;
      const float z = clean_[i];
      const std::int16_t part = part_of_pixel_[i];
      if (z == 0.0f || part == kBackgroundPart) continue;
      const Eigen::Vector3d surface(rays_[i].x() * z, rays_[i].y() * z, z);
      if ((surface - joint_camera).squaredNorm() <= reach2 && BelongsToJoint(parts[part], joint, joint_world))
        return true;
    }
  return false;
}

void DepthCameraSimulator::RenderFrame(int frame, DepthImage* depth, Keypoints2D* keypoints,
                                       SimulationSummary* summary) {
  KINEMO_CHECK(frame >= 0 && frame < motion_.num_frames());
  const int width = options_.width, height = options_.height;
  const int n = width * height;
  std::copy(background_.begin(), background_.end(), clean_.begin());
  std::vector<double> joint_radius;
  const std::vector<BodyPart> parts = BodyParts(motion_, frame, options_.body, build_scale_, forward_, &joint_radius);
  std::fill(part_of_pixel_.begin(), part_of_pixel_.end(), kBackgroundPart);
  KINEMO_CHECK(parts.size() < static_cast<std::size_t>(std::numeric_limits<std::int16_t>::max()));
  for (std::size_t p = 0; p < parts.size(); ++p) {
    const auto label = static_cast<std::int16_t>(p);
    if (parts[p].kind == BodyPart::Kind::kRoundCone)
      RasteriseRoundCone(parts[p], label);
    else
      RasteriseEllipticCylinder(parts[p], label);
  }
  for (int i = 0; i < n; ++i)
    if (clean_[i] < options_.min_range_m || clean_[i] > options_.max_range_m) {
      clean_[i] = 0.0f;
      part_of_pixel_[i] = kBackgroundPart;
    }

  FastRng fast{rng_() | 1};
  const auto& normals = NormalTable();
  if (depth->width() != width || depth->height() != height) *depth = DepthImage(width, height);
  auto& out = depth->mutable_values();
  std::fill(out.begin(), out.end(), 0);
  // Which pixels survive: projector shadows and dropouts at discontinuities.
  invalid_.assign(n, 0);
  std::vector<std::uint8_t>& invalid = invalid_;
  const float jump = static_cast<float>(options_.edge_jump_m);
  const double fb = options_.focal_px * options_.baseline_m;
  for (int v = 0; v < height; ++v) {
    const float* row = clean_.data() + static_cast<std::ptrdiff_t>(v) * width;
    std::uint8_t* inv = invalid.data() + static_cast<std::ptrdiff_t>(v) * width;
    for (int u = 0; u + 1 < width; ++u) {
      const float a = row[u], b = row[u + 1];
      if (a == 0.0f || b == 0.0f || std::abs(a - b) <= jump) continue;
      // Dropouts on both sides of a discontinuity (the sensor's matching fails there).
      if (fast.Uniform() < options_.edge_dropout_probability) inv[u] = 1;
      if (fast.Uniform() < options_.edge_dropout_probability) inv[u + 1] = 1;
      // The projector sits baseline_m to the camera's +x: background just left (-x) of a
      // foreground edge receives no pattern; the shadow is f b (1/z_f - 1/z_b) pixels wide.
      if (options_.projector_shadow && b < a - jump) {
        for (int k = u; k >= 0; --k) {
          const float zk = row[k];
          if (zk == 0.0f || zk < b + jump) break;
          if ((u + 1 - k) > fb * (1.0 / b - 1.0 / zk)) break;
          inv[k] = 1;
        }
      }
    }
  }
  for (int v = 0; v + 1 < height; ++v)
    for (int u = 0; u < width; ++u) {
      const float a = clean_[v * width + u], b = clean_[(v + 1) * width + u];
      if (a == 0.0f || b == 0.0f || std::abs(a - b) <= jump) continue;
      if (fast.Uniform() < options_.edge_dropout_probability) invalid[v * width + u] = 1;
      if (fast.Uniform() < options_.edge_dropout_probability) invalid[(v + 1) * width + u] = 1;
    }

  // Noise in the disparity domain: d = f b / z; sigma_z = k z^2 <=> sigma_d = k f b.
  const double sigma_d = options_.noise_coefficient_per_m * fb;
  const double sigma_correlated = sigma_d * std::sqrt(options_.correlated_noise_fraction);
  const double sigma_white = sigma_d * std::sqrt(1.0 - options_.correlated_noise_fraction);
  const int cell = options_.noise_cell_px;
  const int cells_x = width / cell + 2, cells_y = height / cell + 2;
  noise_cells_.resize(static_cast<std::size_t>(cells_x) * cells_y);
  for (auto& c : noise_cells_) c = static_cast<float>(sigma_correlated * normals[fast.Next() % kNormalTableSize]);
  const int offset_x = static_cast<int>(fast.Next() % cell), offset_y = static_cast<int>(fast.Next() % cell);
  std::size_t table_index = fast.Next() % kNormalTableSize;
  const double step = options_.disparity_step_px;
  const double inverse_step = step > 0.0 ? 1.0 / step : 0.0;
  const double units = depth->units_m();
  const double inverse_units = 1.0 / units;
  const auto dropout_threshold = static_cast<std::uint64_t>(options_.random_dropout_probability * 18446744073709551615.0);
  int valid = 0;
  for (int v = 0; v < height; ++v) {
    const float* cells_row = noise_cells_.data() + static_cast<std::ptrdiff_t>((v + offset_y) / cell) * cells_x;
    for (int u = 0; u < width; ++u) {
      const int i = v * width + u;
      const float z = clean_[i];
      table_index = (table_index + 1) & (kNormalTableSize - 1);
      if (z == 0.0f || invalid[i]) continue;
      if (fast.Next() < dropout_threshold) continue;
      double disparity = fb / z + cells_row[(u + offset_x) / cell] + sigma_white * normals[table_index];
      if (disparity <= 0.0) continue;
      // Rounding of positive values as truncation of x + 0.5, inlined: std::round and
      // std::lround are library calls and took 15% of a frame (perf, bench/depth_benchmark).
      if (step > 0.0) disparity = static_cast<double>(static_cast<std::int64_t>(disparity * inverse_step + 0.5)) * step;
      if (disparity <= 0.0) continue;
      const double z_noisy = fb / disparity;
      if (z_noisy < options_.min_range_m || z_noisy > options_.max_range_m) continue;
      out[i] = static_cast<std::uint16_t>(z_noisy * inverse_units + 0.5);
      ++valid;
    }
  }

  // Keypoints: the motion's joints projected, detector-like noise and confidence.
  const auto& layout = motion_.layout();
  const PinholeCamera& key_camera = calibration_.keypoint_camera();
  const RigidTransform key_T_world = calibration_.keypoint_camera_to_world().Inverse();
  *keypoints = Keypoints2D::Undetected(layout.num_joints());
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform;
  SimulationSummary local;
  local.keypoints = layout.num_joints();
  for (int j = 0; j < layout.num_joints(); ++j) {
    if (motion_.is_missing(frame, j)) continue;
    const Eigen::Vector3d world = motion_.position(frame, j);
    const Eigen::Vector3d p_depth = camera_T_world_ * world;
    const Eigen::Vector3d p_key = key_T_world * world;
    const auto pixel = key_camera.Project(p_key);
    if (!pixel || !key_camera.Contains(*pixel)) {
      ++local.out_of_view_keypoints;
      continue;
    }
    // How deep the joint lies inside the body: the most any part containing it covers it
    // (joints outside the core, such as a chest or collar joint, sit inside the trunk).
    double own_depth_m = joint_radius[j];
    for (const BodyPart& part : parts) own_depth_m = std::max(own_depth_m, part.Inside(world));
    // Occluded, as a 2D detector would find it: another part covers the joint's pixel (the
    // surface there lies well in front of the joint's own and belongs to a part the joint is
    // not attached to, or is the wall or floor), or none of the joint's own surface is in
    // sight around it (no pixel within its depth in the body + the margin of its centre lies
    // on a part attached to it). So an arm in front of the trunk, the near leg in front of
    // the far one, or the trunk in front of the far shoulder hide a joint; a neck base seen
    // above the chest's top edge, with the chest's front face at its pixel, does not.
    bool occluded = false;
    if (const auto dp = calibration_.depth_camera.Project(p_depth); dp && calibration_.depth_camera.Contains(*dp)) {
      const double reach_m = own_depth_m + options_.occlusion_margin_m;
      const int u = std::clamp(static_cast<int>(std::lround(dp->x())), 0, width - 1);
      const int v = std::clamp(static_cast<int>(std::lround(dp->y())), 0, height - 1);
      const float surface = clean_[v * width + u];
      if (surface > 0.0f && surface < p_depth.z() - reach_m) {
        const std::int16_t part = part_of_pixel_[v * width + u];
        occluded = part == kBackgroundPart || !BelongsToJoint(parts[part], j, world);
      }
      if (!occluded) occluded = !OwnSurfaceVisible(parts, j, world, p_depth, *dp, reach_m);
    }
    if (uniform(rng_) < options_.miss_probability) {
      ++local.missed_keypoints;
      continue;
    }
    const double sigma_px = options_.keypoint_noise_m * key_camera.fx() / p_key.z() *
                            (occluded ? options_.occluded_noise_factor : 1.0);
    double confidence = options_.min_confidence + (options_.max_confidence - options_.min_confidence) * uniform(rng_);
    if (occluded) {
      confidence *= options_.occluded_confidence_factor;
      ++local.occluded_keypoints;
    }
    keypoints->pixels.col(j) = *pixel + Eigen::Vector2d(normal(rng_), normal(rng_)) * sigma_px;
    keypoints->confidences[j] = confidence;
  }
  if (summary) {
    summary->keypoints += local.keypoints;
    summary->occluded_keypoints += local.occluded_keypoints;
    summary->out_of_view_keypoints += local.out_of_view_keypoints;
    summary->missed_keypoints += local.missed_keypoints;
    summary->valid_depth_fraction += static_cast<double>(valid) / n;  // averaged by the caller
    summary->frames += 1;
  }
}

void SimulateRecording(const Motion& motion, const SimulatorOptions& options, const std::filesystem::path& directory,
                       const RecordingWriterOptions& writer_options, SimulationSummary* summary) {
  const auto start = std::chrono::steady_clock::now();
  DepthCameraSimulator simulator(motion, options);
  RecordingInfo info;
  info.rate_hz = motion.rate_hz() > 0.0 ? motion.rate_hz() : motion.EstimatedRateHz();
  if (!(info.rate_hz > 0.0)) info.rate_hz = 30.0;
  info.layout = motion.layout_ptr();
  info.calibration = simulator.calibration();
  info.metadata = {{"generator", "kinemo simulate (our own structured-light model, docs/DEPTH.md)"},
                   {"source_motion", motion.metadata.source_file},
                   {"distance_m", fmt::format("{}", options.distance_m)},
                   {"angle_deg", fmt::format("{}", options.angle_deg)},
                   {"body", BodyModelName(options.body)},
                   {"build_scale", fmt::format("{:.4f}", simulator.build_scale())},
                   {"seed", fmt::format("{}", options.seed)}};
  const auto& md = motion.metadata;
  if (!md.subject.empty()) info.metadata["subject"] = md.subject;
  if (!md.action.empty()) info.metadata["action"] = md.action;
  if (!md.repetition.empty()) info.metadata["repetition"] = md.repetition;
  if (!md.label.empty()) info.metadata["label"] = md.label;
  RecordingWriter writer(directory, info, writer_options);
  SimulationSummary local;
  local.build_scale = simulator.build_scale();
  DepthImage depth;
  Keypoints2D keypoints;
  for (int f = 0; f < motion.num_frames(); ++f) {
    simulator.RenderFrame(f, &depth, &keypoints, &local);
    writer.WriteFrame(depth, &keypoints);
  }
  if (local.frames > 0) local.valid_depth_fraction /= local.frames;
  local.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (summary) *summary = local;
}

}  // namespace kinemo::depth
