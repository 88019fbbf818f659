#include "services/orchestrator/dataset_export.h"

#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <string>

#include "common/file.h"
#include "common/image_proto.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"

namespace sitenav::orchestrator {
namespace {

namespace fs = std::filesystem;

constexpr int kWidth = 4, kHeight = 3;

class DatasetExportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("sitenav_dataset_export_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

// A frame whose colour is (b, g, r) = (step, 10 * step, 100) and whose depth at (row, col) is
// step + 0.25 * row + 0.5 * col metres, the given encoding.
RecordedStep Step(int i, v1::Action action, v1::ImageEncoding depth_encoding) {
  RecordedStep step;
  cv::Mat bgr(kHeight, kWidth, CV_8UC3, cv::Scalar(i, 10 * i, 100));
  step.rgb = *MatToImage(bgr, i == 1 ? v1::IMAGE_ENCODING_PNG : v1::IMAGE_ENCODING_RGB8);
  cv::Mat depth(kHeight, kWidth, CV_32FC1);
  for (int r = 0; r < kHeight; ++r) {
    for (int c = 0; c < kWidth; ++c) depth.at<float>(r, c) = i + 0.25f * r + 0.5f * c;
  }
  if (depth_encoding == v1::IMAGE_ENCODING_DEPTH_U16_MM) {
    cv::Mat mm;
    depth.convertTo(mm, CV_16UC1, 1000.0);
    step.depth = *MatToImage(mm, depth_encoding);
  } else {
    step.depth = *MatToImage(depth, depth_encoding);
  }
  step.action = action;
  return step;
}

TEST(DatasetActionNameTest, SeedWording) {
  EXPECT_EQ(DatasetActionName(v1::ACTION_MOVE_FORWARD), "Move forward");
  EXPECT_EQ(DatasetActionName(v1::ACTION_TURN_LEFT), "Turn left");
  EXPECT_EQ(DatasetActionName(v1::ACTION_TURN_RIGHT), "Turn right");
  EXPECT_EQ(DatasetActionName(v1::ACTION_STOP), "Stop");
  EXPECT_EQ(DatasetActionName(v1::ACTION_TAKE_OFF), "Take off");
}

TEST(EncodeNpyTest, HeaderAsNumpyWritesIt) {
  const float data[6] = {0, 1, 2, 3, 4, 5};
  const std::string npy = EncodeNpyFloat32(data, 2, 3);
  ASSERT_GT(npy.size(), 10u);
  EXPECT_EQ(npy.substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
  const size_t header_len = static_cast<unsigned char>(npy[8]) | (static_cast<unsigned char>(npy[9]) << 8);
  EXPECT_EQ((10 + header_len) % 64, 0u);
  const std::string header = npy.substr(10, header_len);
  EXPECT_EQ(header.rfind("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }", 0), 0u) << header;
  EXPECT_EQ(header.back(), '\n');
  EXPECT_EQ(npy.size(), 10 + header_len + sizeof(data));
  // '<f4' of 1.0f is 00 00 80 3f.
  EXPECT_EQ(npy.substr(10 + header_len + 4, 4), std::string("\x00\x00\x80\x3f", 4));
}

TEST_F(DatasetExportTest, WritesSeed004Layout) {
  RecordedEpisode episode;
  episode.instruction = "find the fire extinguisher\nin the corridor";
  episode.steps.push_back(Step(0, v1::ACTION_TURN_LEFT, v1::IMAGE_ENCODING_DEPTH_U16_MM));
  episode.steps.push_back(Step(1, v1::ACTION_MOVE_FORWARD, v1::IMAGE_ENCODING_DEPTH_F32_M));
  episode.steps.push_back(Step(2, v1::ACTION_STOP, v1::IMAGE_ENCODING_DEPTH_F32_M));
  ASSERT_TRUE(WriteDatasetEpisode(dir_ / "ep-1", episode).ok());

  const fs::path ep = dir_ / "ep-1";
  EXPECT_EQ(*ReadFile(ep / "instruction.txt"), "find the fire extinguisher in the corridor\n");
  EXPECT_EQ(*ReadFile(ep / "actions.txt"), "Turn left\nMove forward\nStop\n");
  int files = 0;
  for (const auto& entry : fs::recursive_directory_iterator(ep)) files += entry.is_regular_file();
  EXPECT_EQ(files, 2 + 3 + 3) << "no stray files (temporaries)";

  for (int i = 0; i < 3; ++i) {
    const fs::path rgb_path = ep / "rgbs" / ("rgb_" + std::to_string(i) + ".png");
    const cv::Mat rgb = cv::imread(rgb_path.string(), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(rgb.empty()) << rgb_path;
    EXPECT_EQ(rgb.type(), CV_8UC3);
    EXPECT_EQ(rgb.cols, kWidth);
    EXPECT_EQ(rgb.rows, kHeight);
    EXPECT_EQ(rgb.at<cv::Vec3b>(2, 3), cv::Vec3b(i, 10 * i, 100));

    auto npy = ReadFile(ep / "depths" / ("depth_" + std::to_string(i) + ".npy"));
    ASSERT_TRUE(npy.ok()) << npy.status();
    ASSERT_EQ(npy->substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
    const size_t header_len = static_cast<unsigned char>((*npy)[8]) | (static_cast<unsigned char>((*npy)[9]) << 8);
    const std::string header = npy->substr(10, header_len);
    EXPECT_NE(header.find("'descr': '<f4'"), std::string::npos) << header;
    EXPECT_NE(header.find("'fortran_order': False"), std::string::npos) << header;
    EXPECT_NE(header.find("'shape': (3, 4)"), std::string::npos) << header;
    ASSERT_EQ(npy->size(), 10 + header_len + 4 * kWidth * kHeight);
    for (int r = 0; r < kHeight; ++r) {
      for (int c = 0; c < kWidth; ++c) {
        float v;
        std::memcpy(&v, npy->data() + 10 + header_len + 4 * (r * kWidth + c), 4);  // little-endian host
        EXPECT_NEAR(v, i + 0.25 * r + 0.5 * c, 1e-3) << "step " << i << " at " << r << "," << c;
      }
    }
  }
}

TEST_F(DatasetExportTest, WriterAddsFramesAsTheyComeAndActionsLast) {
  DatasetEpisodeWriter writer(dir_ / "live");
  ASSERT_TRUE(writer.Add(Step(0, v1::ACTION_MOVE_FORWARD, v1::IMAGE_ENCODING_DEPTH_F32_M)).ok());
  EXPECT_TRUE(fs::exists(dir_ / "live" / "rgbs" / "rgb_0.png")) << "written at once";
  EXPECT_FALSE(fs::exists(dir_ / "live" / "actions.txt")) << "not before Finish";
  const absl::Status bad = writer.Add(Step(1, v1::ACTION_UNSPECIFIED, v1::IMAGE_ENCODING_DEPTH_F32_M));
  EXPECT_NE(bad.message().find("steps[1].action"), std::string::npos) << bad;
  ASSERT_TRUE(writer.Add(Step(1, v1::ACTION_STOP, v1::IMAGE_ENCODING_DEPTH_U16_MM)).ok());
  EXPECT_EQ(writer.size(), 2u);
  ASSERT_TRUE(writer.Finish("go").ok());
  EXPECT_EQ(*ReadFile(dir_ / "live" / "actions.txt"), "Move forward\nStop\n");
  EXPECT_EQ(*ReadFile(dir_ / "live" / "instruction.txt"), "go\n");
  EXPECT_TRUE(fs::exists(dir_ / "live" / "depths" / "depth_1.npy"));
  EXPECT_FALSE(fs::exists(dir_ / "live" / "rgbs" / "rgb_2.png"));
}

TEST_F(DatasetExportTest, RefusesUnsetActionAndBadFrames) {
  RecordedEpisode episode;
  episode.steps.push_back(Step(0, v1::ACTION_UNSPECIFIED, v1::IMAGE_ENCODING_DEPTH_F32_M));
  absl::Status status = WriteDatasetEpisode(dir_ / "ep", episode);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("steps[0].action"), std::string::npos) << status;
  episode.steps[0].action = v1::ACTION_STOP;
  episode.steps[0].depth.set_data("short");
  status = WriteDatasetEpisode(dir_ / "ep", episode);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_NE(status.message().find("steps[0].depth"), std::string::npos) << status;
  EXPECT_FALSE(fs::exists(dir_ / "ep" / "actions.txt"));
}

}  // namespace
}  // namespace sitenav::orchestrator
