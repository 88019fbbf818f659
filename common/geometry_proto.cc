#include "common/geometry_proto.h"

#include <cmath>

#include "absl/strings/str_cat.h"

namespace sitenav {

Eigen::Vector3d FromProto(const v1::Point3& p) { return {p.x_m(), p.y_m(), p.z_m()}; }
Eigen::Vector2d FromProto(const v1::Point2& p) { return {p.x_m(), p.y_m()}; }

Eigen::Quaterniond FromProto(const v1::Quaternion& q) {
  Eigen::Quaterniond out(q.w(), q.x(), q.y(), q.z());
  if (out.squaredNorm() == 0.0) return Eigen::Quaterniond::Identity();
  out.normalize();
  return out;
}

Eigen::Isometry3d FromProto(const v1::Pose3& pose) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = FromProto(pose.orientation()).toRotationMatrix();
  out.translation() = FromProto(pose.position());
  return out;
}

Eigen::Isometry2d FromProto(const v1::Pose2& pose) {
  Eigen::Isometry2d out = Eigen::Isometry2d::Identity();
  out.linear() = Eigen::Rotation2Dd(pose.yaw_rad()).toRotationMatrix();
  out.translation() = Eigen::Vector2d(pose.x_m(), pose.y_m());
  return out;
}

std::vector<Eigen::Vector2d> FromProto(const v1::Polygon2& polygon) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(polygon.vertices_size());
  for (const v1::Point2& p : polygon.vertices()) out.push_back(FromProto(p));
  return out;
}

Eigen::AlignedBox3d FromProto(const v1::Box3& box) { return {FromProto(box.min()), FromProto(box.max())}; }

void ToProto(const Eigen::Vector3d& p, v1::Point3* out) {
  out->set_x_m(p.x());
  out->set_y_m(p.y());
  out->set_z_m(p.z());
}

void ToProto(const Eigen::Vector2d& p, v1::Point2* out) {
  out->set_x_m(p.x());
  out->set_y_m(p.y());
}

void ToProto(const Eigen::Quaterniond& q, v1::Quaternion* out) {
  out->set_w(q.w());
  out->set_x(q.x());
  out->set_y(q.y());
  out->set_z(q.z());
}

void ToProto(const Eigen::Isometry3d& pose, v1::Pose3* out) {
  ToProto(Eigen::Vector3d(pose.translation()), out->mutable_position());
  ToProto(Eigen::Quaterniond(pose.rotation()).normalized(), out->mutable_orientation());
}

void ToProto(const Eigen::Isometry2d& pose, v1::Pose2* out) {
  out->set_x_m(pose.translation().x());
  out->set_y_m(pose.translation().y());
  out->set_yaw_rad(Eigen::Rotation2Dd(pose.rotation()).angle());
}

void ToProto(const std::vector<Eigen::Vector2d>& polygon, v1::Polygon2* out) {
  out->clear_vertices();
  for (const Eigen::Vector2d& p : polygon) ToProto(p, out->add_vertices());
}

void ToProto(const Eigen::AlignedBox3d& box, v1::Box3* out) {
  ToProto(Eigen::Vector3d(box.min()), out->mutable_min());
  ToProto(Eigen::Vector3d(box.max()), out->mutable_max());
}

namespace {

absl::Status CheckFinite(double value, std::string_view field, std::string_view component) {
  if (std::isfinite(value)) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(std::string(field), ".", std::string(component), ": ", value, " is not a finite number"));
}

}  // namespace

absl::Status ValidatePoint(const v1::Point3& point, std::string_view field) {
  for (auto [value, name] : {std::pair{point.x_m(), "x_m"}, {point.y_m(), "y_m"}, {point.z_m(), "z_m"}}) {
    absl::Status status = CheckFinite(value, field, name);
    if (!status.ok()) return status;
  }
  return absl::OkStatus();
}

absl::Status ValidatePose(const v1::Pose3& pose, std::string_view field) {
  absl::Status status = ValidatePoint(pose.position(), std::string(field) + ".position");
  if (!status.ok()) return status;
  const v1::Quaternion& q = pose.orientation();
  const std::string orientation = std::string(field) + ".orientation";
  for (auto [value, name] : {std::pair{q.w(), "w"}, {q.x(), "x"}, {q.y(), "y"}, {q.z(), "z"}}) {
    status = CheckFinite(value, orientation, name);
    if (!status.ok()) return status;
  }
  const double norm2 = q.w() * q.w() + q.x() * q.x() + q.y() * q.y() + q.z() * q.z();
  if (norm2 != 0.0 && (norm2 < 1e-12 || !std::isfinite(norm2))) {
    return absl::InvalidArgumentError(absl::StrCat(orientation, ": quaternion of norm ", std::sqrt(norm2),
                                                   " cannot be normalised"));
  }
  return absl::OkStatus();
}

}  // namespace sitenav
