// Conversions between Eigen types and the geometry messages of proto/sitenav/v1/geometry.proto; the one
// place SiteNav does them.
//
//   Eigen::Isometry3d camera_in_world = FromProto(request.camera_pose());
//   ToProto(camera_in_world, response.mutable_pose());
#ifndef SITENAV_COMMON_GEOMETRY_PROTO_H_
#define SITENAV_COMMON_GEOMETRY_PROTO_H_

#include <vector>

#include "Eigen/Core"
#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "sitenav/v1/geometry.pb.h"

namespace sitenav {

Eigen::Vector3d FromProto(const v1::Point3& p);
Eigen::Vector2d FromProto(const v1::Point2& p);
// An all-zero quaternion (unset) is the identity; others are normalised.
Eigen::Quaterniond FromProto(const v1::Quaternion& q);
Eigen::Isometry3d FromProto(const v1::Pose3& pose);
// Rotation about +Z by yaw_rad and translation in the plane.
Eigen::Isometry2d FromProto(const v1::Pose2& pose);
std::vector<Eigen::Vector2d> FromProto(const v1::Polygon2& polygon);
Eigen::AlignedBox3d FromProto(const v1::Box3& box);

void ToProto(const Eigen::Vector3d& p, v1::Point3* out);
void ToProto(const Eigen::Vector2d& p, v1::Point2* out);
void ToProto(const Eigen::Quaterniond& q, v1::Quaternion* out);
void ToProto(const Eigen::Isometry3d& pose, v1::Pose3* out);
void ToProto(const Eigen::Isometry2d& pose, v1::Pose2* out);
void ToProto(const std::vector<Eigen::Vector2d>& polygon, v1::Polygon2* out);
void ToProto(const Eigen::AlignedBox3d& box, v1::Box3* out);

// Checks that every coordinate is finite and the quaternion is zero (unset) or normalisable; the error
// names `field` ("camera_pose.orientation: w is NaN").
absl::Status ValidatePose(const v1::Pose3& pose, std::string_view field);
absl::Status ValidatePoint(const v1::Point3& point, std::string_view field);

}  // namespace sitenav

#endif  // SITENAV_COMMON_GEOMETRY_PROTO_H_
