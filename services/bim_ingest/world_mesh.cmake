# The building world mesh (GLB for the simulator); included from CMakeLists.txt.
sitenav_library(sitenav_bim_world_mesh SOURCES world_mesh.cc DEPS sitenav_bim sitenav_world_mesh
                PRIVATE_DEPS ${SITENAV_GLU_LIBRARY})

if(SITENAV_BUILD_TESTS)
  sitenav_test(bim_world_mesh_test SOURCES world_mesh_test.cc DEPS sitenav_bim_world_mesh TinyGLTF::TinyGLTF
               LABELS shared_data)
  target_compile_definitions(bim_world_mesh_test PRIVATE
    SITENAV_IFC_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/ifc"
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
