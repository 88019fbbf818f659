# Scenes for the simulator's tests and benchmarks (sim/testing/scenes.h): synthetic blocks, the sample
# building read through BIM ingestion, clutter boxes, corridor views, PNGs of a render; included from
# CMakeLists.txt. Not linked into the simulator or the service.
sitenav_library(sitenav_sim_test_scenes SOURCES testing/scenes.cc
                DEPS sitenav_sim_render sitenav_bim_world_mesh sitenav_common
                PRIVATE_DEPS opencv_core opencv_imgcodecs)
