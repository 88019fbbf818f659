# The simulator's world (Bullet collision world of a world mesh), robot profiles and motion with collision;
# included from CMakeLists.txt. Bullet stays private: no public header includes it.
sitenav_library(sitenav_sim_world SOURCES world.cc robot_profile.cc motion.cc
                DEPS sitenav_world_mesh Eigen3::Eigen absl::status absl::statusor
                PRIVATE_DEPS ${BULLET_LIBRARIES} absl::strings)
# SYSTEM: Bullet's headers do not build warning-free under -Wall -Wextra.
target_include_directories(sitenav_sim_world SYSTEM PRIVATE ${BULLET_INCLUDE_DIRS})

if(SITENAV_BUILD_TESTS)
  # The synthetic meshes and the sample building come from the simulator test scenes (sim/testing.cmake).
  sitenav_test(sim_world_test SOURCES world_test.cc DEPS sitenav_sim_world sitenav_sim_test_scenes)
  sitenav_test(sim_robot_profile_test SOURCES robot_profile_test.cc DEPS sitenav_sim_world)
  sitenav_test(sim_motion_test SOURCES motion_test.cc DEPS sitenav_sim_world sitenav_sim_test_scenes)
  target_compile_definitions(sim_motion_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
