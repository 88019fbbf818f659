# Dataset export in seed 004's layout (issue 9 item 6): recorded frames and actions -> instruction.txt,
# actions.txt, rgbs/rgb_<i>.png, depths/depth_<i>.npy per episode.
sitenav_library(sitenav_orchestrator_dataset SOURCES dataset_export.cc
                DEPS sitenav_proto absl::status
                PRIVATE_DEPS sitenav_image_proto sitenav_common opencv_core absl::strings)

# The runner records episodes asked to (RunOptions.record_dataset) in this layout as they run.
target_link_libraries(sitenav_orchestrator_runner PRIVATE sitenav_orchestrator_dataset)

if(SITENAV_BUILD_TESTS)
  sitenav_test(orchestrator_dataset_export_test SOURCES dataset_export_test.cc
               DEPS sitenav_orchestrator_dataset sitenav_image_proto sitenav_common opencv_core opencv_imgcodecs)
endif()
