# Grid planners (issue 6 item 6): inflated cost maps, 8-connected A*, Hybrid-A* with Dubins / Reeds-Shepp
# expansions, the path smoother, land-air B-spline trajectories, and their proto conversions.
# Included from CMakeLists.txt.

# The algorithms: plain C++ over cost maps, no protos in their headers.
sitenav_library(sitenav_planner_grid
  SOURCES cost_map.cc grid_astar.cc steering_curves.cc hybrid_astar.cc path_smoother.cc trajectory.cc
  DEPS absl::status absl::statusor Eigen3::Eigen
  PRIVATE_DEPS sitenav_image_proto sitenav_proto absl::strings absl::flat_hash_map opencv_core opencv_imgproc)

# PlanGridPath / OptimizeTrajectory: validation and conversion between planner.proto and the algorithms.
sitenav_library(sitenav_planner_grid_proto SOURCES grid_proto.cc
  DEPS sitenav_planner_grid sitenav_proto gRPC::grpc++ absl::time
  PRIVATE_DEPS sitenav_common sitenav_geometry_proto absl::strings)

if(SITENAV_BUILD_TESTS)
  sitenav_library(sitenav_planner_grid_testing SOURCES grid_testing.cc DEPS sitenav_planner_grid)
  sitenav_test(planner_cost_map_test SOURCES cost_map_test.cc DEPS sitenav_planner_grid_testing opencv_core opencv_imgcodecs)
  sitenav_test(planner_grid_astar_test SOURCES grid_astar_test.cc DEPS sitenav_planner_grid_testing)
  sitenav_test(planner_steering_curves_test SOURCES steering_curves_test.cc DEPS sitenav_planner_grid_testing)
  sitenav_test(planner_hybrid_astar_test SOURCES hybrid_astar_test.cc DEPS sitenav_planner_grid_testing)
  sitenav_test(planner_path_smoother_test SOURCES path_smoother_test.cc DEPS sitenav_planner_grid_testing)
  sitenav_test(planner_grid_proto_test SOURCES grid_proto_test.cc DEPS sitenav_planner_grid_proto sitenav_planner_grid_testing)
  sitenav_test(planner_trajectory_test SOURCES trajectory_test.cc DEPS sitenav_planner_grid_testing)
endif()
