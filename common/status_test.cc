#include "common/status.h"

#include "grpcpp/support/status.h"
#include "gtest/gtest.h"

namespace sitenav {
namespace {

TEST(StatusTest, EveryCodeKeepsItsNumberAndMessageBothWays) {
  for (int code = 1; code <= 16; ++code) {
    absl::Status status(static_cast<absl::StatusCode>(code), "IFC line 12: expected '('");
    grpc::Status grpc_status = ToGrpcStatus(status);
    EXPECT_EQ(static_cast<int>(grpc_status.error_code()), code);
    EXPECT_EQ(grpc_status.error_message(), "IFC line 12: expected '('");
    absl::Status back = FromGrpcStatus(grpc_status);
    EXPECT_EQ(back, status);
  }
  EXPECT_TRUE(ToGrpcStatus(absl::OkStatus()).ok());
  EXPECT_TRUE(FromGrpcStatus(grpc::Status::OK).ok());
}

TEST(StatusTest, AnnotatePrefixesErrorsAndLeavesOkAlone) {
  EXPECT_TRUE(Annotate(absl::OkStatus(), "loading").ok());
  absl::Status annotated = Annotate(absl::NotFoundError("no building b1"), "episode e7");
  EXPECT_EQ(annotated.code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(annotated.message(), "episode e7: no building b1");
}

absl::Status FailIfNegative(int x, int* calls) {
  ++*calls;
  if (x < 0) return absl::InvalidArgumentError("x: negative");
  return absl::OkStatus();
}

absl::Status TwoSteps(int first, int second, int* calls) {
  SITENAV_RETURN_IF_ERROR(FailIfNegative(first, calls));
  SITENAV_RETURN_IF_ERROR(FailIfNegative(second, calls));
  return absl::OkStatus();
}

TEST(StatusTest, ReturnIfErrorStopsAtTheFirstError) {
  int calls = 0;
  EXPECT_TRUE(TwoSteps(1, 2, &calls).ok());
  EXPECT_EQ(calls, 2);
  calls = 0;
  absl::Status status = TwoSteps(-1, 2, &calls);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(calls, 1);
}

absl::StatusOr<std::unique_ptr<int>> MakeBox(int x) {
  if (x == 0) return absl::OutOfRangeError("x: zero");
  return std::make_unique<int>(x);
}

absl::StatusOr<int> SumOfBoxes(int a, int b) {
  SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<int> first, MakeBox(a));  // move-only values work
  SITENAV_ASSIGN_OR_RETURN(auto second, MakeBox(b));                 // twice on adjacent lines
  return *first + *second;
}

TEST(StatusTest, AssignOrReturnAssignsValuesAndPropagatesErrors) {
  absl::StatusOr<int> sum = SumOfBoxes(3, 4);
  ASSERT_TRUE(sum.ok());
  EXPECT_EQ(*sum, 7);
  EXPECT_EQ(SumOfBoxes(0, 4).status().code(), absl::StatusCode::kOutOfRange);
  EXPECT_EQ(SumOfBoxes(3, 0).status().message(), "x: zero");
}

}  // namespace
}  // namespace sitenav
