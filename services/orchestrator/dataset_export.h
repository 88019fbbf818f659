// Recorded episodes written as a dataset in seed 004's layout (VLN-Go2-Matterport), one folder per episode:
//
//   <episode_dir>/instruction.txt      the instruction, one line
//   <episode_dir>/actions.txt          one action name per line ("Move forward", "Turn left", "Stop", ...)
//   <episode_dir>/rgbs/rgb_<i>.png     the colour frame action i was decided on (8-bit BGR PNG)
//   <episode_dir>/depths/depth_<i>.npy its depth, float32 metres (0 = no return), NumPy .npy format 1.0
//
//   RecordedEpisode episode;
//   episode.instruction = "go to the fire extinguisher";
//   episode.steps.push_back({frame.rgb(), frame.depth(), v1::ACTION_MOVE_FORWARD});
//   SITENAV_RETURN_IF_ERROR(WriteDatasetEpisode(root / "ep-1", episode));
//
// Files are written atomically one by one (common/file.h); a failed write leaves earlier files in place.
// An episode can also be written as it runs, frame by frame (DatasetEpisodeWriter); actions.txt comes
// last, so a folder with actions.txt has all its frames. Thread-compatible: no shared state.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_DATASET_EXPORT_H_
#define SITENAV_SERVICES_ORCHESTRATOR_DATASET_EXPORT_H_

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "sitenav/v1/image.pb.h"
#include "sitenav/v1/types.pb.h"

namespace sitenav::orchestrator {

// One step of a recorded episode: the observation and the action taken from it.
struct RecordedStep {
  // Colour frame in any encoding common/image_proto.h decodes (RGB8, PNG, JPEG; PNG is copied as is).
  v1::Image rgb;
  // Depth frame: DEPTH_U16_MM, DEPTH_F32_M or 16-bit PNG in millimetres.
  v1::Image depth;
  v1::Action action = v1::ACTION_UNSPECIFIED;
};

struct RecordedEpisode {
  // Natural-language instruction (or the task's description); newlines are written as spaces.
  std::string instruction;
  std::vector<RecordedStep> steps;
};

// Writes `episode` under `episode_dir` (created with its parents). INVALID_ARGUMENT naming the step
// when a frame cannot be decoded or an action is unset; INTERNAL when a file cannot be written.
absl::Status WriteDatasetEpisode(const std::filesystem::path& episode_dir, const RecordedEpisode& episode);

// One episode written step by step while it runs:
//
//   DatasetEpisodeWriter writer(dir);
//   SITENAV_RETURN_IF_ERROR(writer.Add({rgb, depth, v1::ACTION_MOVE_FORWARD}));   // rgbs/rgb_0.png ...
//   SITENAV_RETURN_IF_ERROR(writer.Finish("go to the fire extinguisher"));        // instruction, actions
class DatasetEpisodeWriter {
 public:
  explicit DatasetEpisodeWriter(std::filesystem::path episode_dir) : dir_(std::move(episode_dir)) {}

  // Writes frame i (i = the steps added so far) and keeps its action; errors as WriteDatasetEpisode's.
  absl::Status Add(const RecordedStep& step);
  // Writes instruction.txt and actions.txt.
  absl::Status Finish(const std::string& instruction);
  size_t size() const { return actions_.size(); }

 private:
  const std::filesystem::path dir_;
  std::vector<v1::Action> actions_;
};

// The seed 004 name of `action`: MOVE_FORWARD -> "Move forward", TAKE_OFF -> "Take off".
std::string DatasetActionName(v1::Action action);

// A NumPy .npy (format version 1.0) file of a C-order float32 array of shape (rows, cols),
// little-endian ('<f4'), header padded to a multiple of 64 bytes as numpy writes it.
std::string EncodeNpyFloat32(const float* data, uint32_t rows, uint32_t cols);

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_DATASET_EXPORT_H_
