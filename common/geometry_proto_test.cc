#include "common/geometry_proto.h"

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sitenav {
namespace {

using ::testing::HasSubstr;

constexpr double kPi = 3.14159265358979323846;

// A uniformly distributed rotation: a normalised 4-vector of independent normals.
Eigen::Quaterniond RandomRotation(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  Eigen::Quaterniond q(normal(rng), normal(rng), normal(rng), normal(rng));
  return q.normalized();
}

Eigen::Vector3d RandomVector3(std::mt19937& rng) {
  std::uniform_real_distribution<double> coordinate(-100.0, 100.0);
  return {coordinate(rng), coordinate(rng), coordinate(rng)};
}

// Points travel unchanged, coordinate by coordinate.
TEST(GeometryProtoTest, Point3AndPoint2RoundTripExactly) {
  std::mt19937 rng(1);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d p = RandomVector3(rng);
    v1::Point3 proto;
    ToProto(p, &proto);
    EXPECT_EQ(proto.x_m(), p.x());
    EXPECT_EQ(proto.y_m(), p.y());
    EXPECT_EQ(proto.z_m(), p.z());
    EXPECT_EQ(FromProto(proto), p);

    const Eigen::Vector2d q = p.head<2>();
    v1::Point2 proto2;
    ToProto(q, &proto2);
    EXPECT_EQ(proto2.x_m(), q.x());
    EXPECT_EQ(proto2.y_m(), q.y());
    EXPECT_EQ(FromProto(proto2), q);
  }
}

// Unit quaternions round-trip; non-unit ones are normalised; all-zero (unset) means identity.
TEST(GeometryProtoTest, QuaternionIsNormalisedAndUnsetIsIdentity) {
  std::mt19937 rng(2);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Quaterniond q = RandomRotation(rng);
    v1::Quaternion proto;
    ToProto(q, &proto);
    EXPECT_EQ(proto.w(), q.w());
    EXPECT_EQ(proto.z(), q.z());
    EXPECT_TRUE(FromProto(proto).coeffs().isApprox(q.coeffs(), 1e-15));
  }

  v1::Quaternion scaled;  // 90 degrees about +Z, scaled by 4
  scaled.set_w(4 * std::sqrt(0.5));
  scaled.set_z(4 * std::sqrt(0.5));
  const Eigen::Quaterniond normalised = FromProto(scaled);
  EXPECT_NEAR(normalised.norm(), 1.0, 1e-15);
  EXPECT_NEAR(normalised.w(), std::sqrt(0.5), 1e-15);
  EXPECT_NEAR(normalised.z(), std::sqrt(0.5), 1e-15);
  EXPECT_TRUE((normalised * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-15));

  const Eigen::Quaterniond unset = FromProto(v1::Quaternion());
  EXPECT_EQ(unset.w(), 1.0);
  EXPECT_EQ(unset.vec(), Eigen::Vector3d::Zero());
}

// Random poses survive Eigen -> proto -> Eigen: the transforms agree to 1e-12.
TEST(GeometryProtoTest, Pose3RoundTripPreservesTheTransform) {
  std::mt19937 rng(3);
  for (int i = 0; i < 200; ++i) {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = RandomRotation(rng).toRotationMatrix();
    pose.translation() = RandomVector3(rng);
    v1::Pose3 proto;
    ToProto(pose, &proto);
    EXPECT_NEAR(proto.position().x_m(), pose.translation().x(), 1e-12);
    const Eigen::Isometry3d back = FromProto(proto);
    EXPECT_LT((back.matrix() - pose.matrix()).cwiseAbs().maxCoeff(), 1e-12) << "pose " << i;
    const Eigen::Vector3d point = RandomVector3(rng);
    EXPECT_LT((back * point - pose * point).norm(), 1e-11);
  }
  // An empty Pose3 is the identity transform.
  EXPECT_TRUE(FromProto(v1::Pose3()).isApprox(Eigen::Isometry3d::Identity()));
}

// Yaw comes back wrapped into (-pi, pi]; the transform of a point is rotation about +Z then translation.
TEST(GeometryProtoTest, Pose2WrapsYawAndTransformsPoints) {
  v1::Pose2 proto;
  proto.set_x_m(1.0);
  proto.set_y_m(2.0);
  proto.set_yaw_rad(kPi / 2);
  const Eigen::Isometry2d pose = FromProto(proto);
  EXPECT_TRUE((pose * Eigen::Vector2d(1.0, 0.0)).isApprox(Eigen::Vector2d(1.0, 3.0), 1e-12));
  EXPECT_TRUE((pose * Eigen::Vector2d(0.0, 2.0)).isApprox(Eigen::Vector2d(-1.0, 2.0), 1e-12));

  for (double yaw : {3 * kPi / 2, -3 * kPi / 2, 7.0, -7.0, 0.25, 2 * kPi + 0.5}) {
    v1::Pose2 in;
    in.set_x_m(-3.0);
    in.set_y_m(0.5);
    in.set_yaw_rad(yaw);
    v1::Pose2 out;
    ToProto(FromProto(in), &out);
    EXPECT_GT(out.yaw_rad(), -kPi - 1e-12) << "yaw " << yaw;
    EXPECT_LE(out.yaw_rad(), kPi + 1e-12) << "yaw " << yaw;
    const double wrapped = std::remainder(yaw, 2 * kPi);  // the same angle in [-pi, pi]
    EXPECT_NEAR(std::remainder(out.yaw_rad() - wrapped, 2 * kPi), 0.0, 1e-12) << "yaw " << yaw;
    EXPECT_NEAR(out.x_m(), -3.0, 1e-12);
    EXPECT_NEAR(out.y_m(), 0.5, 1e-12);
  }
  v1::Pose2 three_halves;
  three_halves.set_yaw_rad(3 * kPi / 2);
  v1::Pose2 out;
  ToProto(FromProto(three_halves), &out);
  EXPECT_NEAR(out.yaw_rad(), -kPi / 2, 1e-12);
}

// Polygons keep their vertices in order, and ToProto replaces what the message held.
TEST(GeometryProtoTest, Polygon2RoundTripReplacesVertices) {
  const std::vector<Eigen::Vector2d> square = {{0, 0}, {4, 0}, {4, 3}, {0, 3}, {-1.5, 1.25}};
  v1::Polygon2 proto;
  proto.add_vertices()->set_x_m(99.0);  // stale content to be replaced
  ToProto(square, &proto);
  ASSERT_EQ(proto.vertices_size(), 5);
  EXPECT_EQ(proto.vertices(4).x_m(), -1.5);
  EXPECT_EQ(proto.vertices(4).y_m(), 1.25);
  EXPECT_EQ(FromProto(proto), square);

  ToProto(std::vector<Eigen::Vector2d>{}, &proto);
  EXPECT_EQ(proto.vertices_size(), 0);
  EXPECT_TRUE(FromProto(proto).empty());
}

// Boxes keep their corners.
TEST(GeometryProtoTest, Box3RoundTrip) {
  const Eigen::AlignedBox3d box(Eigen::Vector3d(-1, -2, 0), Eigen::Vector3d(3, 4, 2.5));
  v1::Box3 proto;
  ToProto(box, &proto);
  EXPECT_EQ(proto.min().y_m(), -2.0);
  EXPECT_EQ(proto.max().z_m(), 2.5);
  const Eigen::AlignedBox3d back = FromProto(proto);
  EXPECT_EQ(back.min(), box.min());
  EXPECT_EQ(back.max(), box.max());
}

// Every non-finite component is rejected with its full field path; finite ones and the unset quaternion pass.
TEST(GeometryProtoTest, ValidatePoseNamesTheNonFiniteField) {
  const double bad_values[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                               -std::numeric_limits<double>::infinity()};
  const std::vector<std::string> fields = {"position.x_m",  "position.y_m",  "position.z_m", "orientation.w",
                                           "orientation.x", "orientation.y", "orientation.z"};
  for (double bad : bad_values) {
    for (size_t i = 0; i < fields.size(); ++i) {
      v1::Pose3 pose;
      pose.mutable_orientation()->set_w(1.0);
      switch (i) {
        case 0: pose.mutable_position()->set_x_m(bad); break;
        case 1: pose.mutable_position()->set_y_m(bad); break;
        case 2: pose.mutable_position()->set_z_m(bad); break;
        case 3: pose.mutable_orientation()->set_w(bad); break;
        case 4: pose.mutable_orientation()->set_x(bad); break;
        case 5: pose.mutable_orientation()->set_y(bad); break;
        case 6: pose.mutable_orientation()->set_z(bad); break;
      }
      const absl::Status status = ValidatePose(pose, "camera_pose");
      EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << fields[i] << " = " << bad;
      EXPECT_THAT(std::string(status.message()), HasSubstr("camera_pose." + fields[i] + ":")) << bad;
    }
  }

  v1::Pose3 valid;
  valid.mutable_position()->set_x_m(1e6);
  valid.mutable_orientation()->set_z(2.0);  // not unit, but normalisable
  EXPECT_TRUE(ValidatePose(valid, "camera_pose").ok());
  EXPECT_TRUE(ValidatePose(v1::Pose3(), "camera_pose").ok());  // unset orientation = identity

  v1::Pose3 degenerate;
  degenerate.mutable_orientation()->set_w(1e-7);
  const absl::Status status = ValidatePose(degenerate, "camera_pose");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("camera_pose.orientation"));
}

// ValidatePoint names the coordinate under the caller's field name.
TEST(GeometryProtoTest, ValidatePointNamesTheCoordinate) {
  v1::Point3 point;
  EXPECT_TRUE(ValidatePoint(point, "goal").ok());
  point.set_y_m(std::numeric_limits<double>::quiet_NaN());
  absl::Status status = ValidatePoint(point, "goal");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("goal.y_m:"));
  point.set_y_m(0.0);
  point.set_z_m(-std::numeric_limits<double>::infinity());
  status = ValidatePoint(point, "goal");
  EXPECT_THAT(std::string(status.message()), HasSubstr("goal.z_m:"));
}

}  // namespace
}  // namespace sitenav
