# CPU rendering of the simulator's cameras (RGB, depth, semantic class and instance); included from
# CMakeLists.txt. The renderer depends on the WorldMesh alone; its tests' scenes are sim/testing.cmake's.
sitenav_library(sitenav_sim_render SOURCES renderer.cc DEPS sitenav_world_mesh Eigen3::Eigen
                PRIVATE_DEPS Threads::Threads)

if(SITENAV_BUILD_TESTS)
  sitenav_test(sim_renderer_test SOURCES renderer_test.cc DEPS sitenav_sim_test_scenes)
  target_compile_definitions(sim_renderer_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
