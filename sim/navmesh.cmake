# The navmesh (Recast/Detour) of a world for one robot; included from CMakeLists.txt.
sitenav_library(sitenav_sim_navmesh SOURCES navmesh.cc DEPS sitenav_world_mesh absl::status absl::statusor Eigen3::Eigen
                PRIVATE_DEPS absl::strings RecastNavigation::Recast RecastNavigation::Detour)

if(SITENAV_BUILD_TESTS)
  # Synthetic blocks and the sample building come from the simulator test scenes (sim/testing.cmake).
  sitenav_test(sim_navmesh_test SOURCES navmesh_test.cc DEPS sitenav_sim_navmesh sitenav_sim_test_scenes)
  target_compile_definitions(sim_navmesh_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
